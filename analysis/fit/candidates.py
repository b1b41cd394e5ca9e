"""Candidates files: what ``hpm fit`` may vary to match measured targets.

A candidates file (``targets/candidates.yaml``) names the base scenario, the
fixed changes to it, what the rig computer derives for each candidate rig,
and the parameters to fit: dotted scenario keys with bounds, scale and the
reason the range is plausible. It is checked whole before anything runs;
each problem raises :class:`~hpm.analysis.errors.TargetsError` naming the
file, the field, the value and what is allowed.
"""

from __future__ import annotations

import dataclasses as dc
import math

from hpm.plant.errors import ScenarioError
from hpm.plant.scenario import apply_overrides, check_name, scenario_from_document

from ..errors import TargetsError
from ..sweep.spec import scenario_key, study_scenario
from .reading import check_keys, is_number, read_document, resolve_targets_path, text

__all__ = ["Candidate", "Candidates", "DERIVED_KEYS", "SCALES", "FINE_GRID", "load_candidates"]

# What the rig computer derives for each candidate rig (never fitted).
DERIVED_KEYS = ("controller.k1_V_per_mm_s", "controller.k2_V_per_N",
                "controller.counterbalance_error_N", "controller.mass_estimate_factor")
_CANDIDATE_TOP = ("name", "description", "scenario", "set", "controller", "parameters")
_CONTROLLER_KEYS = ("calibration", "counterbalance_force_N", "mass_estimate_factor", "reason")
_CALIBRATION_RUN_KEYS = ("duration_s", "window_start_s", "reason")
_PARAMETER_KEYS = ("low", "high", "scale", "step", "start", "reason")
SCALES = ("linear", "log")
# A parameter on a grid of at least this many steps is polished as a
# continuous one (the run length on its 10 ms samples); a coarser one
# (the computer's delay in whole plant steps) is left to CMA-ES.
FINE_GRID = 50


@dc.dataclass(frozen=True)
class Candidate:
    """One fitted parameter: a dotted scenario key, its bounds and scale.

    The optimiser works in the unit interval: ``u = (x - low) / (high -
    low)``, or of ``log x`` for ``scale: log``. ``step``, when given, puts
    every value on the grid ``low + k step`` (a delay that must be a whole
    number of plant steps)."""

    key: str
    low: float
    high: float
    scale: str
    reason: str
    start: float
    step: float | None = None

    def to_unit(self, x: float) -> float:
        if self.scale == "log":
            return (math.log(x) - math.log(self.low)) / (math.log(self.high) - math.log(self.low))
        return (x - self.low) / (self.high - self.low)

    def from_unit(self, u: float) -> float:
        u = min(max(float(u), 0.0), 1.0)
        if self.scale == "log":
            x = math.exp(math.log(self.low) + u * (math.log(self.high) - math.log(self.low)))
        else:
            x = self.low + u * (self.high - self.low)
        if self.step is not None:
            x = self.low + round((x - self.low) / self.step) * self.step
        # Ten significant digits: the value written to fitted.yaml is the value run.
        return float(f"{min(max(x, self.low), self.high):.10g}")

    @property
    def unit_step(self) -> float | None:
        """``step`` in the unit interval (linear scale only)."""
        return None if self.step is None else self.step / (self.high - self.low)

    @property
    def polished(self) -> bool:
        """On a grid of at least :data:`FINE_GRID` steps (or none): smooth
        enough for a least-squares polish by finite differences."""
        return self.step is None or (self.high - self.low) / self.step >= FINE_GRID

    def unit_span(self, x: float) -> float:
        """d value / d unit coordinate at ``x``."""
        if self.scale == "log":
            return x * (math.log(self.high) - math.log(self.low))
        return self.high - self.low

    def difference_step(self, step: float) -> float:
        """A finite-difference step in the unit interval: ``step``, and at
        least two grid steps (one on a grid coarser than :data:`FINE_GRID`)."""
        if self.step is None:
            return step
        return max(step, (2.0 if self.polished else 1.0) * self.unit_step)


def support_force(scenario) -> float:
    """The force the rig's passive support carries [N]; 0 for a rig without one."""
    return float(getattr(scenario.rig.support, "counterbalance_force_N", 0.0))


@dc.dataclass(frozen=True)
class Candidates:
    """A checked candidates file."""

    name: str
    source: str
    description: str
    scenario_name: str
    document: dict               # the base scenario with ``set`` applied
    parameters: tuple[Candidate, ...]
    calibration_duration_s: float
    calibration_window_start_s: float
    # The rig computer's support model [N] and mass estimate (Table 1).
    controller_counterbalance_N: float
    mass_estimate_factor: float
    controller_reason: str = ""
    # The dotted keys ``set`` fixes in the base scenario.
    fixed: tuple = ()

    @property
    def keys(self) -> list[str]:
        return [p.key for p in self.parameters]


def load_candidates(name_or_path) -> Candidates:
    """Load and check a candidates file (see the module docstring).

    Every parameter must be a number field of the scenario, not one the rig
    computer derives (:data:`DERIVED_KEYS`); its bounds must lie in the
    field's own range (the scenario is checked at each bound) and its
    ``reason`` must say why the range is plausible.

    Raises
    ------
    TargetsError
    """
    path = resolve_targets_path(name_or_path, "candidates")
    source = str(path)
    doc = read_document(path, "candidates")
    check_keys(doc, _CANDIDATE_TOP, source, "document")
    name = check_name(doc.get("name", path.stem), source, error=TargetsError)
    description = text(doc.get("description", ""), source, "description")
    base, scenario_path, scenario = study_scenario(doc, path.parent, source, TargetsError)
    where = f"{scenario_path} (as {source} sets it)"
    controller = _controller_model(doc.get("controller", {}) or {}, scenario, source)
    raw = doc.get("parameters")
    if not isinstance(raw, dict) or not raw:
        raise TargetsError(source, "parameters", raw, "must be a mapping of dotted scenario "
                           "keys to {low, high, scale, reason}")
    parameters = tuple(_candidate(str(key), spec, base, source, where)
                       for key, spec in raw.items())
    return Candidates(name=name, source=source, description=description,
                      scenario_name=scenario.name, document=base, parameters=parameters,
                      **controller, fixed=tuple(str(k) for k in doc.get("set", {}) or {}))


def _controller_model(controller: dict, scenario, source: str) -> dict:
    """The file's ``controller`` section: how the rig computer's calibration
    runs, its support model and mass estimate, checked."""
    check_keys(controller, _CONTROLLER_KEYS, source, "controller")
    calibration = controller.get("calibration", {}) or {}
    check_keys(calibration, _CALIBRATION_RUN_KEYS, source, "controller.calibration")
    duration = calibration.get("duration_s", 1.0)
    window = calibration.get("window_start_s", 0.3)
    if not is_number(duration) or not 0.05 <= duration <= 10.0:
        raise TargetsError(source, "controller.calibration.duration_s", duration,
                           "must be a number of seconds in [0.05, 10]")
    if not is_number(window) or not 0 <= window < duration - 0.04:
        raise TargetsError(source, "controller.calibration.window_start_s", window,
                           f"must be in [0, duration_s - 0.04 = {duration - 0.04:g}) s: the "
                           "slope needs a few samples")
    support = controller.get("counterbalance_force_N", support_force(scenario))
    if not is_number(support):
        raise TargetsError(source, "controller.counterbalance_force_N", support,
                           "must be a finite number [N]")
    mass = controller.get("mass_estimate_factor", 1.0)
    if not is_number(mass) or not 1e-3 <= mass <= 100:
        raise TargetsError(source, "controller.mass_estimate_factor", mass,
                           "must be a number in [0.001, 100]")
    return {"calibration_duration_s": float(duration), "calibration_window_start_s": float(window),
            "controller_counterbalance_N": float(support), "mass_estimate_factor": float(mass),
            "controller_reason": text(controller.get("reason", ""), source, "controller.reason")}


def _candidate(key: str, spec, base: dict, source: str, where: str) -> Candidate:
    field = f"parameters.{key}"
    value, tp = scenario_key(key, base, source, field, TargetsError)
    if tp is not float or not is_number(value):
        raise TargetsError(source, field, value, f"must be a number field (a list item by "
                           f"index, rig.valve.k1_V_per_mm_s[0]); '{key}' is "
                           f"{getattr(tp, '__name__', tp)}")
    bare = key.split("[")[0]
    if bare in DERIVED_KEYS:
        raise TargetsError(source, field, key, "is derived for each candidate rig (eq. 30 "
                           "calibration, Table 1 masses, the support model), not fitted")
    check_keys(spec, _PARAMETER_KEYS, source, field)
    for required in ("low", "high", "reason"):
        if required not in spec:
            raise TargetsError(source, f"{field}.{required}", None, "missing; each parameter "
                               "needs low, high and the reason its range is plausible")
    low = spec["low"]
    high = spec["high"]
    for name, v in (("low", low), ("high", high)):
        if not is_number(v):
            raise TargetsError(source, f"{field}.{name}", v, "must be a finite number")
    if not low < high:
        raise TargetsError(source, f"{field}.high", high, f"must be > low = {low:g}")
    scale = spec.get("scale", "linear")
    if scale not in SCALES:
        raise TargetsError(source, f"{field}.scale", scale, f"must be one of {list(SCALES)}")
    if scale == "log" and low <= 0:
        raise TargetsError(source, f"{field}.low", low, "must be > 0 on a log scale")
    reason = spec["reason"]
    if not isinstance(reason, str) or len(reason.split()) < 3:
        raise TargetsError(source, f"{field}.reason", reason, "must say in words why the "
                           "range is plausible for this rig")
    step = spec.get("step")
    if step is not None:
        if not is_number(step) or step <= 0 or scale != "linear":
            raise TargetsError(source, f"{field}.step", step, "must be a number > 0, on a "
                               "linear scale")
        count = (high - low) / step
        if abs(count - round(count)) > 1e-9 or round(count) < 1:
            raise TargetsError(source, f"{field}.step", step, f"must divide high - low = "
                               f"{high - low:g} into whole steps")
    start = spec.get("start", min(max(float(value), float(low)), float(high)))
    if not is_number(start) or not low <= start <= high:
        raise TargetsError(source, f"{field}.start", start, f"must be in [{low:g}, {high:g}]")
    for name, bound in (("low", low), ("high", high)):
        try:
            scenario_from_document(apply_overrides(base, [(key, float(bound))], source),
                                   where, "candidate")
        except ScenarioError as err:
            raise TargetsError(source, f"{field}.{name}", bound, f"the scenario refuses it: "
                               f"'{err.field}' {err.allowed}") from None
    return Candidate(key=key, low=float(low), high=float(high), scale=scale,
                     reason=" ".join(reason.split()), start=float(start),
                     step=None if step is None else float(step))
