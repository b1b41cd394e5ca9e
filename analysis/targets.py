"""The two data files of ``hpm fit``: what was measured (targets) and what
may be varied to match it (candidates).

A targets file (``targets/paper_table3.yaml``) holds measured IAE values
(eq. 31, per trajectory, controller and cylinder, mm s), optionally the
calibrated valve constants (Section 5.2, eq. 30) and relations between
IAE values that a text states without numbers (the lost Table 4)::

    name: my_rig
    iae:
      - {trajectory: 1, controller: a, cylinder: 1, iae_mm_s: 41.06}
    calibration:
      k1_V_per_mm_s: [0.0206, 0.0191, 0.0202]
      k2_V_per_N: [0.0470, 0.0314, 0.0314]
    relations:
      - name: force_helps_cylinder_1
        numerator: {trajectory: 1, controller: d, cylinder: 1}
        denominator: {trajectory: 1, controller: c, cylinder: 1}
        below: 0.8                 # or above, or about with tolerance

A candidates file (``targets/candidates.yaml``) names the base scenario, the
fixed changes to it, what the rig computer derives for each candidate rig,
and the parameters to fit: dotted scenario keys with bounds, scale and the
reason the range is plausible. Both files are checked whole before anything
runs; each problem raises :class:`TargetsError` naming the file, the field,
the value and what is allowed.
"""

from __future__ import annotations

import dataclasses as dc
import math
from pathlib import Path

from hpm import data_path
from hpm.plant.overrides import apply_overrides
from hpm.plant.scenario import (
    ScenarioError,
    load_yaml_text,
    read_text_file,
    resolve_scenario_path,
    scenario_from_document,
)

__all__ = [
    "TargetsError",
    "Target",
    "Relation",
    "Targets",
    "Candidate",
    "Candidates",
    "TARGETS_DIR",
    "DERIVED_KEYS",
    "load_targets",
    "load_candidates",
    "select_targets",
    "resolve_targets_path",
]

TARGETS_DIR = data_path("targets")
# What the rig computer derives for each candidate rig (never fitted).
DERIVED_KEYS = ("controller.k1_V_per_mm_s", "controller.k2_V_per_N",
                "controller.counterbalance_error_N", "controller.mass_estimate_factor")
_TARGET_KEYS = ("name", "description", "source", "iae", "calibration", "relations")
_IAE_KEYS = ("trajectory", "controller", "cylinder", "iae_mm_s", "source")
_CALIBRATION_KEYS = ("k1_V_per_mm_s", "k2_V_per_N", "source")
_RELATION_KEYS = ("name", "numerator", "denominator", "below", "above", "about", "tolerance",
                  "source")
_TERM_KEYS = ("trajectory", "controller", "cylinder")
_CANDIDATE_TOP = ("name", "description", "scenario", "set", "controller", "parameters")
_CONTROLLER_KEYS = ("calibration", "counterbalance_force_N", "mass_estimate_factor", "reason")
_CALIBRATION_RUN_KEYS = ("duration_s", "window_start_s", "reason")
_PARAMETER_KEYS = ("low", "high", "scale", "step", "start", "reason")
SCALES = ("linear", "log")
# A parameter on a grid of at least this many steps is polished as a
# continuous one (the run length on its 10 ms samples); a coarser one
# (the computer's delay in whole plant steps) is left to CMA-ES.
FINE_GRID = 50
CYLINDERS = (1, 2, 3)
# Selection words of --fit-on besides controllers and trajectories.
ALL, CALIBRATION, RELATIONS = "all", "calibration", "relations"


class TargetsError(ScenarioError):
    """A targets or candidates file that cannot be used: names the source,
    field, value and allowed range."""


def _number(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


@dc.dataclass(frozen=True)
class Target:
    """One measured value.

    ``kind`` is ``iae`` (``value`` in mm s, of ``controller`` on
    ``trajectory``), ``k1`` (V/(mm/s)) or ``k2`` (V/N) (calibrated
    constants, ``controller`` and ``trajectory`` empty); ``cylinder`` 1-3.
    """

    kind: str
    controller: str
    trajectory: str
    cylinder: int
    value: float
    source: str = ""

    @property
    def label(self) -> str:
        if self.kind == "iae":
            return f"{_short(self.controller)}{self.trajectory}.{self.cylinder}"
        return f"{self.kind}.{self.cylinder}"

    @property
    def run(self) -> tuple[str, str] | None:
        """The (controller, trajectory) run it is read from; None for a constant."""
        return (self.controller, self.trajectory) if self.kind == "iae" else None

    @property
    def unit(self) -> str:
        return {"iae": "mm s", "k1": "V/(mm/s)", "k2": "V/N"}[self.kind]


def _short(controller: str) -> str:
    import hpm.diagrams.variants  # noqa: F401  (registers the paper's controllers)
    from hpm.diagrams.registry import controller_entry

    return controller_entry(controller).alias or controller


@dc.dataclass(frozen=True)
class Relation:
    """``sum(numerator IAEs) / sum(denominator IAEs)`` below, above or about
    a bound; each side is ``(controller, trajectory, cylinders)``."""

    name: str
    numerator: tuple
    denominator: tuple
    below: float | None = None
    above: float | None = None
    about: float | None = None
    tolerance: float = 0.1
    source: str = ""

    @property
    def runs(self) -> set:
        return {(c, t) for c, t, _ in (self.numerator, self.denominator)}

    def ratio(self, iae: dict) -> float:
        """The ratio from ``iae[(controller, trajectory)]`` (three values [mm s])."""
        def total(side):
            controller, trajectory, cylinders = side
            return sum(iae[(controller, trajectory)][c - 1] for c in cylinders)

        return total(self.numerator) / total(self.denominator)

    def holds(self, ratio: float) -> bool:
        if not math.isfinite(ratio):
            return False
        if self.about is not None:
            return abs(ratio / self.about - 1.0) <= self.tolerance
        return ((self.below is None or ratio < self.below)
                and (self.above is None or ratio > self.above))

    def residual(self, ratio: float) -> float:
        """Log distance of ``ratio`` from what the relation states (0 when
        it holds an interval; ``log(ratio / about)`` for ``about``)."""
        if self.about is not None:
            return math.log(ratio / self.about)
        if self.below is not None and ratio >= self.below:
            return math.log(ratio / self.below)
        if self.above is not None and ratio <= self.above:
            return math.log(ratio / self.above)
        return 0.0

    def statement(self) -> str:
        def side(s):
            controller, trajectory, cylinders = s
            cyl = "+".join(map(str, cylinders))
            return f"{_short(controller)}{trajectory}.{cyl}"

        if self.about is not None:
            bound = f"about {self.about:g} (within {self.tolerance:.0%})"
        else:
            parts = ([f"> {self.above:g}"] if self.above is not None else []) + \
                    ([f"< {self.below:g}"] if self.below is not None else [])
            bound = " and ".join(parts)
        return f"{side(self.numerator)} / {side(self.denominator)} {bound}"


@dc.dataclass(frozen=True)
class Targets:
    """A checked targets file."""

    name: str
    source: str
    description: str
    values: tuple[Target, ...]
    relations: tuple[Relation, ...]
    # trajectory label -> 1, 2 or a WaypointTrajectory
    trajectories: dict

    @property
    def runs(self) -> set:
        """Every (controller, trajectory) run the targets and relations read."""
        runs = {t.run for t in self.values if t.run is not None}
        for relation in self.relations:
            runs |= relation.runs
        return runs

    def terms(self) -> list[str]:
        """The words ``--fit-on`` accepts for these targets."""
        controllers = sorted({_short(t.controller) for t in self.values if t.kind == "iae"})
        trajectories = sorted({t.trajectory for t in self.values if t.kind == "iae"})
        words = [ALL] + controllers + trajectories
        if any(t.kind != "iae" for t in self.values):
            words.append(CALIBRATION)
        if self.relations:
            words.append(RELATIONS)
        return words


def resolve_targets_path(name_or_path, field: str = "targets") -> Path:
    """A path as given, or ``targets/NAME.yaml`` of the shipped targets."""
    path = Path(name_or_path)
    if path.is_file():
        return path
    candidate = TARGETS_DIR / f"{name_or_path}.yaml"
    if candidate.is_file():
        return candidate
    raise TargetsError(str(name_or_path), field, str(name_or_path), "no such file; give a path "
                       f"or one of {sorted(p.stem for p in TARGETS_DIR.glob('*.yaml'))}")


def _read(path: Path):
    source = str(path)
    doc = load_yaml_text(read_text_file(path), source)
    if not isinstance(doc, dict):
        raise TargetsError(source, "document", doc, "must be a mapping")
    return doc


def _keys(mapping, allowed, source: str, where: str) -> None:
    if not isinstance(mapping, dict):
        raise TargetsError(source, where, mapping, f"must be a mapping with keys {list(allowed)}")
    for key in mapping:
        if key not in allowed:
            field = f"{where}.{key}" if where != "document" else str(key)
            raise TargetsError(source, field, mapping[key], f"unknown key; allowed are "
                               f"{list(allowed)}")


def _text(value, source: str, field: str) -> str:
    if not isinstance(value, str):
        raise TargetsError(source, field, value, "must be a string")
    return value


def _controller(value, source: str, field: str) -> str:
    from hpm.diagrams.registry import controller_entry, controllers
    from hpm.diagrams.variants import controller_name

    try:
        return controller_name(str(value))
    except ValueError:
        aliases = [controller_entry(c).alias for c in controllers()]
        raise TargetsError(source, field, value, f"unknown controller; must be one of "
                           f"{list(controllers())} or an alias {[a for a in aliases if a]}"
                           ) from None


def _trajectory(value, source: str, field: str, here: Path, known: dict) -> str:
    from hpm.systems.trajectories import TrajectoryError, load_waypoints

    if value in (1, 2, "1", "2") and not isinstance(value, bool):
        known[str(value)] = int(value)
        return str(value)
    if isinstance(value, str) and value.endswith((".yaml", ".yml")):
        path = here / value if (here / value).is_file() else Path(value)
        if not path.is_file():
            raise TargetsError(source, field, value, "unknown trajectory: no such waypoint file "
                               "(paths are relative to the targets file)")
        try:
            known[path.stem] = load_waypoints(path)
        except (TrajectoryError, ScenarioError) as err:
            raise TargetsError(source, field, value, f"not a usable waypoint file ({err})"
                               ) from None
        return path.stem
    raise TargetsError(source, field, value, "unknown trajectory; must be 1, 2 or a waypoint "
                       "file *.yaml")


def _cylinder(value, source: str, field: str, many: bool = False) -> tuple:
    items = value if (many and isinstance(value, list)) else [value]
    if not items or not all(isinstance(c, int) and not isinstance(c, bool) and c in CYLINDERS
                            for c in items) or len(set(items)) != len(items):
        allowed = "cylinder out of range; must be 1, 2 or 3" + (
            " or a list of them" if many else "")
        raise TargetsError(source, field, value, allowed)
    return tuple(items)


def _positive(value, source: str, field: str, what: str) -> float:
    if not _number(value) or value <= 0:
        raise TargetsError(source, field, value, f"{what} must be a finite number > 0")
    return float(value)


def load_targets(name_or_path) -> Targets:
    """Load and check a targets file.

    Parameters
    ----------
    name_or_path : str or Path
        A YAML file, or a name in the shipped ``targets/`` (``paper_table3``).

    Returns
    -------
    Targets

    Raises
    ------
    TargetsError
        On the first problem: an unknown key, controller or trajectory, a
        cylinder outside 1-3, an IAE or constant that is not > 0, a value
        given twice, a relation without a bound or with a bad one.
    """
    path = resolve_targets_path(name_or_path)
    source = str(path)
    doc = _read(path)
    _keys(doc, _TARGET_KEYS, source, "document")
    here = path.parent
    name = doc.get("name", path.stem)
    if not isinstance(name, str) or not name:
        raise TargetsError(source, "name", name, "must be a non-empty string")
    description = _text(doc.get("description", ""), source, "description")
    top_source = _text(doc.get("source", ""), source, "source")
    trajectories: dict = {}
    values: list[Target] = []
    seen = {}

    iae = doc.get("iae", [])
    if not isinstance(iae, list):
        raise TargetsError(source, "iae", iae, "must be a list of {trajectory, controller, "
                           "cylinder, iae_mm_s} entries")
    for k, entry in enumerate(iae):
        where = f"iae[{k}]"
        _keys(entry, _IAE_KEYS, source, where)
        for required in ("trajectory", "controller", "cylinder", "iae_mm_s"):
            if required not in entry:
                raise TargetsError(source, f"{where}.{required}", None, "missing; each entry "
                                   "needs trajectory, controller, cylinder and iae_mm_s")
        trajectory = _trajectory(entry["trajectory"], source, f"{where}.trajectory", here,
                                 trajectories)
        controller = _controller(entry["controller"], source, f"{where}.controller")
        (cylinder,) = _cylinder(entry["cylinder"], source, f"{where}.cylinder")
        value = _positive(entry["iae_mm_s"], source, f"{where}.iae_mm_s", "an IAE [mm s]")
        key = ("iae", controller, trajectory, cylinder)
        if key in seen:
            raise TargetsError(source, where, entry, f"gives the same value as {seen[key]}")
        seen[key] = where
        values.append(Target("iae", controller, trajectory, cylinder, value,
                             _text(entry.get("source", ""), source, f"{where}.source")))

    calibration = doc.get("calibration")
    if calibration is not None:
        _keys(calibration, _CALIBRATION_KEYS, source, "calibration")
        cal_source = _text(calibration.get("source", ""), source, "calibration.source")
        for kind, key in (("k1", "k1_V_per_mm_s"), ("k2", "k2_V_per_N")):
            given = calibration.get(key)
            if given is None:
                continue
            field = f"calibration.{key}"
            if not isinstance(given, list) or len(given) != 3:
                raise TargetsError(source, field, given, "must be a list of 3 constants, one "
                                   "per cylinder")
            for i, v in enumerate(given):
                values.append(Target(kind, "", "", i + 1, _positive(
                    v, source, f"{field}[{i}]", "a calibrated constant"), cal_source))

    relations = []
    raw = doc.get("relations", [])
    if not isinstance(raw, list):
        raise TargetsError(source, "relations", raw, "must be a list of relations")
    names = set()
    for k, entry in enumerate(raw):
        where = f"relations[{k}]"
        relations.append(_relation(entry, source, where, here, trajectories, names))
    if not values and not relations:
        raise TargetsError(source, "iae", [], "a targets file needs at least one IAE value, "
                           "calibrated constant or relation")
    return Targets(name=name, source=source, description=description or top_source,
                   values=tuple(values), relations=tuple(relations),
                   trajectories=trajectories)


def _relation(entry, source, where, here, trajectories, names) -> Relation:
    _keys(entry, _RELATION_KEYS, source, where)
    name = entry.get("name", where)
    if not isinstance(name, str) or not name or name in names:
        raise TargetsError(source, f"{where}.name", name, "bad relation: needs a name of its "
                           "own (a non-empty string used once)")
    names.add(name)
    sides = []
    for side in ("numerator", "denominator"):
        term = entry.get(side)
        field = f"{where}.{side}"
        if term is None:
            raise TargetsError(source, field, None, "bad relation: missing; give "
                               "{trajectory, controller, cylinder}")
        _keys(term, _TERM_KEYS, source, field)
        for required in _TERM_KEYS:
            if required not in term:
                raise TargetsError(source, f"{field}.{required}", None, "missing")
        sides.append((_controller(term["controller"], source, f"{field}.controller"),
                      _trajectory(term["trajectory"], source, f"{field}.trajectory", here,
                                  trajectories),
                      _cylinder(term["cylinder"], source, f"{field}.cylinder", many=True)))
    if sides[0] == sides[1]:
        raise TargetsError(source, where, entry, "bad relation: numerator and denominator "
                           "are the same")
    bounds = {}
    for key in ("below", "above", "about"):
        if key in entry:
            bounds[key] = _positive(entry[key], source, f"{where}.{key}", "a ratio")
    if not bounds:
        raise TargetsError(source, where, entry, "bad relation: needs 'below', 'above' (or "
                           "both) or 'about'")
    if "about" in bounds and len(bounds) > 1:
        raise TargetsError(source, f"{where}.about", bounds["about"], "bad relation: 'about' "
                           "takes no 'below' or 'above'")
    if "below" in bounds and "above" in bounds and not bounds["above"] < bounds["below"]:
        raise TargetsError(source, f"{where}.below", bounds["below"], f"bad relation: must "
                           f"be > above = {bounds['above']:g}")
    tolerance = entry.get("tolerance", 0.1)
    if "tolerance" in entry and "about" not in bounds:
        raise TargetsError(source, f"{where}.tolerance", tolerance, "bad relation: a "
                           "tolerance goes with 'about'")
    if not _number(tolerance) or not 0 < tolerance < 1:
        raise TargetsError(source, f"{where}.tolerance", tolerance, "must be a relative "
                           "tolerance in (0, 1)")
    return Relation(name, sides[0], sides[1], below=bounds.get("below"),
                    above=bounds.get("above"), about=bounds.get("about"),
                    tolerance=float(tolerance),
                    source=_text(entry.get("source", ""), source, f"{where}.source"))


def select_targets(targets: Targets, fit_on: str):
    """Split ``targets`` by a ``--fit-on`` selection.

    ``fit_on`` is a comma-separated list of words, their union: ``all``; a
    controller or its alias (``a``: that controller's IAE values); a
    trajectory (``1``); a pair ``a:1``; ``calibration`` (the calibrated
    constants); ``relations``.

    Returns
    -------
    (fitted values, held-out values, fitted relations, held-out relations)
    """
    from hpm.diagrams.variants import controller_name

    words = [w.strip() for w in str(fit_on).split(",")]
    allowed = targets.terms()
    chosen_values, chosen_relations = set(), set()
    for word in words:
        picked = None
        if word == ALL:
            chosen_values |= set(targets.values)
            chosen_relations |= set(targets.relations)
            continue
        if word in (CALIBRATION, "k"):
            picked = {t for t in targets.values if t.kind != "iae"}
        elif word == RELATIONS:
            if not targets.relations:
                picked = set()
            else:
                chosen_relations |= set(targets.relations)
                continue
        else:
            controller, _, trajectory = word.partition(":")
            try:
                name = controller_name(controller) if controller else None
            except ValueError:
                name = None
            if name is not None and (not trajectory or trajectory in targets.trajectories):
                picked = {t for t in targets.values if t.kind == "iae" and t.controller == name
                          and (not trajectory or t.trajectory == trajectory)}
            elif not trajectory and word in targets.trajectories:
                picked = {t for t in targets.values if t.kind == "iae" and t.trajectory == word}
        if not picked:
            raise TargetsError("--fit-on", "--fit-on", word, f"selects nothing in "
                               f"'{targets.name}'; use a comma-separated list of {allowed} "
                               "or CONTROLLER:TRAJECTORY")
        chosen_values |= picked
    fitted = tuple(t for t in targets.values if t in chosen_values)
    held = tuple(t for t in targets.values if t not in chosen_values)
    fitted_rel = tuple(r for r in targets.relations if r in chosen_relations)
    held_rel = tuple(r for r in targets.relations if r not in chosen_relations)
    return fitted, held, fitted_rel, held_rel


# --- candidates ---------------------------------------------------------------------------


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

    def difference_step(self, step: float) -> float:
        """A finite-difference step in the unit interval: ``step``, and at
        least two grid steps (one on a grid coarser than :data:`FINE_GRID`)."""
        if self.step is None:
            return step
        return max(step, (2.0 if self.polished else 1.0) * self.unit_step)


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
    doc = _read(path)
    _keys(doc, _CANDIDATE_TOP, source, "document")
    name = doc.get("name", path.stem)
    if not isinstance(name, str) or not name:
        raise TargetsError(source, "name", name, "must be a non-empty string")
    description = _text(doc.get("description", ""), source, "description")
    scenario_ref = doc.get("scenario", "paper")
    if not isinstance(scenario_ref, str) or not scenario_ref:
        raise TargetsError(source, "scenario", scenario_ref, "must be a scenario name or path")
    local = path.parent / scenario_ref
    try:
        scenario_path = local if local.is_file() else resolve_scenario_path(scenario_ref)
    except ScenarioError:
        raise TargetsError(source, "scenario", scenario_ref, "no such scenario; give a path "
                           "(relative to the candidates file) or a name in scenarios/") from None
    base = load_yaml_text(read_text_file(scenario_path), str(scenario_path)) or {}
    fixed = doc.get("set", {}) or {}
    if not isinstance(fixed, dict):
        raise TargetsError(source, "set", fixed, "must be a mapping of dotted scenario keys "
                           "to values")
    base = apply_overrides(base, [(str(k), v) for k, v in fixed.items()], f"{source}: set")
    where = f"{scenario_path} (as {source} sets it)"
    scenario = scenario_from_document(base, where, scenario_path.stem)

    controller = doc.get("controller", {}) or {}
    _keys(controller, _CONTROLLER_KEYS, source, "controller")
    calibration = controller.get("calibration", {}) or {}
    _keys(calibration, _CALIBRATION_RUN_KEYS, source, "controller.calibration")
    duration = calibration.get("duration_s", 1.0)
    window = calibration.get("window_start_s", 0.3)
    if not _number(duration) or not 0.05 <= duration <= 10.0:
        raise TargetsError(source, "controller.calibration.duration_s", duration,
                           "must be a number of seconds in [0.05, 10]")
    if not _number(window) or not 0 <= window < duration - 0.04:
        raise TargetsError(source, "controller.calibration.window_start_s", window,
                           f"must be in [0, duration_s - 0.04 = {duration - 0.04:g}) s: the "
                           "slope needs a few samples")
    support = controller.get("counterbalance_force_N", scenario.rig.support.counterbalance_force_N)
    if not _number(support):
        raise TargetsError(source, "controller.counterbalance_force_N", support,
                           "must be a finite number [N]")
    mass = controller.get("mass_estimate_factor", 1.0)
    if not _number(mass) or not 1e-3 <= mass <= 100:
        raise TargetsError(source, "controller.mass_estimate_factor", mass,
                           "must be a number in [0.001, 100]")
    reason = _text(controller.get("reason", ""), source, "controller.reason")

    raw = doc.get("parameters")
    if not isinstance(raw, dict) or not raw:
        raise TargetsError(source, "parameters", raw, "must be a mapping of dotted scenario "
                           "keys to {low, high, scale, reason}")
    parameters = tuple(_candidate(str(key), spec, base, source, where)
                       for key, spec in raw.items())
    return Candidates(name=name, source=source, description=description,
                      scenario_name=scenario.name, document=base, parameters=parameters,
                      calibration_duration_s=float(duration),
                      calibration_window_start_s=float(window),
                      controller_counterbalance_N=float(support),
                      mass_estimate_factor=float(mass), controller_reason=reason,
                      fixed=tuple(str(k) for k in fixed))


def _candidate(key: str, spec, base: dict, source: str, where: str) -> Candidate:
    from .sweep_spec import scenario_key

    field = f"parameters.{key}"
    value, tp = scenario_key(key, base, source, field, TargetsError)
    if tp is not float or not _number(value):
        raise TargetsError(source, field, value, f"must be a number field (a list item by "
                           f"index, rig.valve.k1_V_per_mm_s[0]); '{key}' is "
                           f"{getattr(tp, '__name__', tp)}")
    bare = key.split("[")[0]
    if bare in DERIVED_KEYS:
        raise TargetsError(source, field, key, "is derived for each candidate rig (eq. 30 "
                           "calibration, Table 1 masses, the support model), not fitted")
    _keys(spec, _PARAMETER_KEYS, source, field)
    for required in ("low", "high", "reason"):
        if required not in spec:
            raise TargetsError(source, f"{field}.{required}", None, "missing; each parameter "
                               "needs low, high and the reason its range is plausible")
    low = spec["low"]
    high = spec["high"]
    for name, v in (("low", low), ("high", high)):
        if not _number(v):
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
        if not _number(step) or step <= 0 or scale != "linear":
            raise TargetsError(source, f"{field}.step", step, "must be a number > 0, on a "
                               "linear scale")
        count = (high - low) / step
        if abs(count - round(count)) > 1e-9 or round(count) < 1:
            raise TargetsError(source, f"{field}.step", step, f"must divide high - low = "
                               f"{high - low:g} into whole steps")
    start = spec.get("start", min(max(float(value), float(low)), float(high)))
    if not _number(start) or not low <= start <= high:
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
