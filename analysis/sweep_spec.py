"""Sweep files: a base scenario, the parameters to vary and how, the runs.

A sweep file is YAML::

    name: monte_carlo
    scenario: paper                 # base scenario: a name in scenarios/ or a path
    set: {rig.actuator: !CompressibleActuator {}}    # fixed changes to the base
    uncertainty: paper              # parameters from scenarios/uncertainty/paper.yaml
    parameters:                     # more parameters, or replacing the uncertainty set's
      rig.friction.coulomb_N: {distribution: uniform, low: 0.0, high: 20.0}
      controller.k1_V_per_mm_s[0]: {distribution: normal, std: 0.03, low: -0.06,
                                    high: 0.06, relative: true}
      rig.payload.mass_kg: {distribution: choice, values: [30.0, 38.5, 45.0]}
      controller.ccpm.kv_per_s: {distribution: grid, values: [20.0, 40.0]}
    controllers: [velocity, ccpm_force]     # names or aliases (default: every registered one)
    trajectories: [1, 2, my_path.yaml]      # paper numbers or waypoint files
    duration_s: 10.0                # default: the scenario's
    samples: 100
    seed: 0

``relative: true`` draws a fraction ``x`` and sets ``base * (1 + x)``. A
``normal`` is truncated to ``[low, high]``. ``grid`` parameters are crossed
with each other; every other parameter is drawn once per sample, from a
generator seeded by ``(seed, sample)`` alone, so sample ``i`` has the same
values whatever the number of samples, workers or the executor. Each sample
at each grid point runs every controller on every trajectory.
"""

from __future__ import annotations

import dataclasses as dc
import hashlib
import itertools
import json
import math
import pickle
from pathlib import Path

import numpy as np

from hpm import data_path
from hpm.plant.overrides import apply_overrides, base_value, field_type, parse_key
from hpm.plant.scenario import (ScenarioError, load_yaml_text, read_text_file,
                                resolve_scenario_path, scenario_from_document)

__all__ = ["SweepError", "Parameter", "SweepSpec", "Run", "load_sweep", "resolve_sweep_path",
           "DISTRIBUTIONS", "SWEEP_DIR", "UNCERTAINTY_DIR"]

SWEEP_DIR = data_path("sweeps")
UNCERTAINTY_DIR = data_path("scenarios", "uncertainty")
DISTRIBUTIONS = ("uniform", "normal", "choice", "grid")
_TOP_KEYS = ("name", "description", "scenario", "set", "uncertainty", "parameters",
             "controllers", "trajectories", "duration_s", "samples", "seed")
_PARAMETER_KEYS = ("distribution", "low", "high", "mean", "std", "values", "weights", "count",
                   "relative", "reason")
_ALLOWED = {
    "uniform": {"low", "high"},
    "normal": {"mean", "std", "low", "high"},
    "choice": {"values", "weights"},
    "grid": {"values", "low", "high", "count"},
}
MAX_SAMPLES = 1_000_000
MAX_RUNS = 10_000_000


class SweepError(ScenarioError):
    """A sweep file that cannot be used: names the source, field, value and allowed range."""


def _number(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


@dc.dataclass(frozen=True)
class Parameter:
    """One scenario value to vary, addressed by its dotted key."""

    key: str
    distribution: str
    base: object
    low: float | None = None
    high: float | None = None
    mean: float | None = None
    std: float | None = None
    values: tuple = ()
    weights: tuple | None = None
    relative: bool = False
    reason: str = ""

    @property
    def is_grid(self) -> bool:
        return self.distribution == "grid"

    def _absolute(self, x):
        return float(self.base) * (1.0 + float(x)) if self.relative else x

    def grid_values(self) -> list:
        """The values of a ``grid`` parameter, in order."""
        return [_plain(self._absolute(v)) for v in self.values]

    def draw(self, rng: np.random.Generator):
        """One value from ``rng`` (one or two uniform draws, whatever the distribution)."""
        if self.distribution == "uniform":
            x = self.low + (self.high - self.low) * rng.random()
        elif self.distribution == "normal":
            from scipy.stats import norm

            # truncated by inverting the CDF between the bounds: one draw, no rejection
            a, b = norm.cdf([(self.low - self.mean) / self.std, (self.high - self.mean) / self.std])
            x = self.mean + self.std * float(norm.ppf(a + (b - a) * rng.random()))
            x = min(max(x, self.low), self.high)
        elif self.distribution == "choice":
            p = None if self.weights is None else np.asarray(self.weights) / sum(self.weights)
            x = self.values[int(rng.choice(len(self.values), p=p))]
        else:
            raise ValueError(f"{self.key}: a grid parameter is not drawn")
        return _plain(self._absolute(x))


def _plain(value):
    """Plain Python values: the scenario document is dumped as YAML."""
    if isinstance(value, np.generic):
        return value.item()
    return value


@dc.dataclass(frozen=True)
class Run:
    """One simulation of a sweep: ``index`` orders the results table."""

    index: int
    sample: int
    grid: int
    controller: str
    trajectory: str
    values: dict  # dotted key -> value, the sweep's parameters only


@dc.dataclass(frozen=True)
class SweepSpec:
    """A checked sweep (see the module docstring for the file)."""

    name: str
    source: str
    scenario_source: str
    scenario_name: str
    scenario_document: dict  # the base scenario with ``set`` applied
    parameters: tuple[Parameter, ...]
    controllers: tuple[str, ...]
    trajectories: tuple[tuple[str, object], ...]  # (label, 1 | 2 | WaypointTrajectory)
    duration_s: float
    samples: int
    seed: int
    description: str = ""

    @property
    def grid_points(self) -> list[dict]:
        grid = [p for p in self.parameters if p.is_grid]
        combos = itertools.product(*(p.grid_values() for p in grid))
        return [dict(zip((p.key for p in grid), combo)) for combo in combos]

    def sample_values(self, sample: int) -> dict:
        """The drawn (non-grid) values of ``sample``, from ``(seed, sample)`` alone."""
        rng = np.random.default_rng(np.random.SeedSequence(self.seed, spawn_key=(sample,)))
        return {p.key: p.draw(rng) for p in self.parameters if not p.is_grid}

    def runs(self) -> list[Run]:
        """Every run, ordered by sample, grid point, controller, trajectory."""
        grid = self.grid_points
        runs = []
        for sample in range(self.samples):
            drawn = self.sample_values(sample)
            for g, point in enumerate(grid):
                values = {p.key: (point if p.is_grid else drawn)[p.key] for p in self.parameters}
                for controller in self.controllers:
                    for label, _ in self.trajectories:
                        runs.append(Run(len(runs), sample, g, controller, label, values))
        return runs

    def with_options(self, *, samples: int | None = None, duration_s: float | None = None):
        """The same sweep with another number of samples or run length."""
        spec = self
        if samples is not None:
            spec = dc.replace(spec, samples=_check_samples(samples, "--samples", "--samples"))
        if duration_s is not None:
            spec = dc.replace(spec, duration_s=_check_duration(duration_s, "--duration",
                                                               "--duration"))
        return spec

    def digest(self) -> str:
        """Identifies what every run computes (not how many samples): results
        made with the same digest can be resumed and extended."""
        trajectories = [(label, data if isinstance(data, int)
                         else hashlib.sha256(pickle.dumps(data)).hexdigest())
                        for label, data in self.trajectories]
        text = json.dumps({
            "scenario": self.scenario_document, "scenario_name": self.scenario_name,
            "parameters": [dc.asdict(p) for p in self.parameters],
            "controllers": self.controllers, "trajectories": trajectories,
            "duration_s": self.duration_s, "seed": self.seed,
        }, sort_keys=True, default=repr)
        return hashlib.sha256(text.encode()).hexdigest()


def resolve_sweep_path(name_or_path) -> Path:
    """A path as given, or a bare name looked up in the shipped ``sweeps/``."""
    return resolve_data_path(name_or_path, SWEEP_DIR, "sweep", SweepError)


def _read_yaml(path: Path, source: str):
    return load_yaml_text(read_text_file(path), source)


def resolve_data_path(name_or_path, folder: Path, field: str, error: type = SweepError) -> Path:
    """A path as given, or ``folder/NAME.yaml`` for a bare name."""
    path = Path(name_or_path)
    if path.is_file():
        return path
    candidate = folder / f"{name_or_path}.yaml"
    if candidate.is_file():
        return candidate
    raise error(str(name_or_path), field, str(name_or_path), f"no such file; give a path or one "
                f"of {sorted(p.stem for p in folder.glob('*.yaml'))}")


def _check_samples(value, source, field="samples") -> int:
    if not (isinstance(value, int) and not isinstance(value, bool) and 1 <= value <= MAX_SAMPLES):
        raise SweepError(source, field, value, f"must be a whole number in [1, {MAX_SAMPLES}]")
    return value


def _check_duration(value, source, field="duration_s") -> float:
    if not (_number(value) and 0 < value <= 3600):
        raise SweepError(source, field, value, "must be a number of seconds in (0, 3600]")
    return float(value)


def load_sweep(name_or_path, overrides=()) -> SweepSpec:
    """Load and check a sweep file, before anything runs.

    Parameters
    ----------
    name_or_path : str or Path
        A sweep YAML, or a name in the shipped ``sweeps/`` (``monte_carlo``).
    overrides : mapping or pairs
        Dotted scenario key -> value, set in the base scenario as ``--set`` does.

    Returns
    -------
    SweepSpec

    Raises
    ------
    SweepError
        Naming the file, the field, the value and what is allowed (a
        :class:`~hpm.plant.scenario.ScenarioError`, as is one about the base
        scenario).
    """
    path = resolve_sweep_path(name_or_path)
    source = str(path)
    doc = _read_yaml(path, source)
    if not isinstance(doc, dict):
        raise SweepError(source, "document", doc, f"must be a mapping with keys {list(_TOP_KEYS)}")
    for key in doc:
        if key not in _TOP_KEYS:
            raise SweepError(source, str(key), doc[key], f"unknown key; a sweep has "
                             f"{list(_TOP_KEYS)}")
    here = path.parent

    name = doc.get("name", path.stem)
    if not isinstance(name, str) or not name:
        raise SweepError(source, "name", name, "must be a non-empty string")
    description = doc.get("description", "")
    if not isinstance(description, str):
        raise SweepError(source, "description", description, "must be a string")

    # the base scenario, its fixed changes, then --set
    scenario_ref = doc.get("scenario", "paper")
    if not isinstance(scenario_ref, str) or not scenario_ref:
        raise SweepError(source, "scenario", scenario_ref, "must be a scenario name or path")
    local = here / scenario_ref
    try:
        scenario_path = local if local.is_file() else resolve_scenario_path(scenario_ref)
    except ScenarioError:
        raise SweepError(source, "scenario", scenario_ref, "no such scenario; give a path "
                         "(relative to the sweep file) or a name in scenarios/") from None
    scenario_source = str(scenario_path)
    base = _read_yaml(scenario_path, scenario_source) or {}
    fixed = doc.get("set", {}) or {}
    if not isinstance(fixed, dict):
        raise SweepError(source, "set", fixed, "must be a mapping of dotted scenario keys "
                         "to values")
    base = apply_overrides(base, [(str(k), v) for k, v in fixed.items()], f"{source}: set")
    if overrides:
        base = apply_overrides(base, overrides, "--set")
    base_scenario = scenario_from_document(base, f"{scenario_source} (as the sweep sets it)",
                                           scenario_path.stem)

    # parameters: the uncertainty set's, then the file's own
    raw = {}
    uncertainty = doc.get("uncertainty")
    if uncertainty is not None:
        raw.update(_uncertainty_parameters(uncertainty, here, source))
    own = doc.get("parameters", {}) or {}
    if not isinstance(own, dict):
        raise SweepError(source, "parameters", own, "must be a mapping of dotted scenario "
                         "keys to distributions")
    raw.update({str(k): (v, source) for k, v in own.items()})
    parameters = tuple(_parameter(key, spec, base, where) for key, (spec, where) in raw.items())

    controllers = _controllers(doc.get("controllers"), source)
    trajectories = _trajectories(doc.get("trajectories", [1, 2]), here, source)
    duration = doc.get("duration_s", base_scenario.simulation.duration_s)
    duration = _check_duration(duration, source)
    samples = _check_samples(doc.get("samples", 1), source)
    seed = doc.get("seed", 0)
    if not (isinstance(seed, int) and not isinstance(seed, bool) and 0 <= seed < 2**63):
        raise SweepError(source, "seed", seed, "must be a whole number >= 0")
    spec = SweepSpec(name=name, source=source, scenario_source=scenario_source,
                     scenario_name=base_scenario.name, scenario_document=base,
                     parameters=parameters, controllers=controllers,
                     trajectories=trajectories, duration_s=duration, samples=samples,
                     seed=seed, description=description)
    runs_per_sample = len(spec.grid_points) * len(controllers) * len(trajectories)
    if samples * runs_per_sample > MAX_RUNS:
        raise SweepError(source, "samples", samples, f"{samples} samples x {runs_per_sample} "
                         f"runs each is more than {MAX_RUNS} runs")
    return spec


def _uncertainty_parameters(ref, here: Path, source: str) -> dict:
    if not isinstance(ref, str) or not ref:
        raise SweepError(source, "uncertainty", ref, "must be a name in scenarios/uncertainty/ "
                         "or a path")
    try:
        candidate = here / ref if (here / ref).is_file() else resolve_data_path(
            ref, UNCERTAINTY_DIR, "uncertainty", SweepError)
    except SweepError as err:
        raise SweepError(source, "uncertainty", ref, err.allowed) from None
    where = str(candidate)
    doc = _read_yaml(candidate, where)
    if not isinstance(doc, dict) or not isinstance(doc.get("parameters"), dict):
        raise SweepError(where, "parameters", None if not isinstance(doc, dict) else
                         doc.get("parameters"), "an uncertainty set must have a mapping "
                         "'parameters' of dotted scenario keys to distributions")
    extra = sorted(set(doc) - {"name", "description", "parameters"})
    if extra:
        raise SweepError(where, extra[0], doc[extra[0]], "unknown key; an uncertainty set has "
                         "['description', 'name', 'parameters']")
    return {str(k): (v, where) for k, v in doc["parameters"].items()}


def scenario_key(key: str, document: dict, source: str, field: str, error=None):
    """``(value in document or default, field type)`` of the dotted scenario
    ``key``; ``error`` (default :class:`SweepError`) names ``field`` when it
    is not a key of the scenario."""
    try:
        parse_key(key, source)
        return base_value(document, key, source), field_type(key, source)
    except ScenarioError as err:
        raise (error or SweepError)(source, field, err.value, f"not a scenario key: "
                                    f"'{err.field}' {err.allowed}") from None


def _parameter(key: str, spec, base_document: dict, source: str) -> Parameter:
    field = f"parameters.{key}"
    base, tp = scenario_key(key, base_document, source, field)
    if not isinstance(spec, dict):
        raise SweepError(source, field, spec, "must be a mapping with 'distribution' and its "
                         "settings")
    for k in spec:
        if k not in _PARAMETER_KEYS:
            raise SweepError(source, f"{field}.{k}", spec[k], f"unknown key; a parameter has "
                             f"{list(_PARAMETER_KEYS)}")
    dist = spec.get("distribution")
    if dist not in DISTRIBUTIONS:
        raise SweepError(source, f"{field}.distribution", dist, f"must be one of "
                         f"{list(DISTRIBUTIONS)}")
    for k in spec:
        if k not in _ALLOWED[dist] | {"distribution", "relative", "reason"}:
            raise SweepError(source, f"{field}.{k}", spec[k], f"does not apply to '{dist}', "
                             f"which takes {sorted(_ALLOWED[dist])}")
    relative = spec.get("relative", False)
    if not isinstance(relative, bool):
        raise SweepError(source, f"{field}.relative", relative, "must be true or false")
    reason = spec.get("reason", "")
    if not isinstance(reason, str):
        raise SweepError(source, f"{field}.reason", reason, "must be a string")
    numeric = tp is float
    if dist in ("uniform", "normal") and not numeric:
        raise SweepError(source, f"{field}.distribution", dist, f"needs a number field; "
                         f"'{key}' is {getattr(tp, '__name__', tp)} (use choice or grid)")
    if relative:
        if not numeric:
            raise SweepError(source, f"{field}.relative", True, f"needs a number field; "
                             f"'{key}' is {getattr(tp, '__name__', tp)}")
        if not _number(base) or base == 0:
            raise SweepError(source, f"{field}.relative", True, f"needs a base value that is "
                             f"a number other than 0; the scenario has {base!r}")

    def num(name, required=True):
        value = spec.get(name)
        if value is None and not required:
            return None
        if not _number(value):
            raise SweepError(source, f"{field}.{name}", value, "must be a finite number")
        return float(value)

    kwargs = dict(key=key, distribution=dist, base=base, relative=relative, reason=reason)
    if dist == "uniform":
        low, high = num("low"), num("high")
        if not low < high:
            raise SweepError(source, f"{field}.high", high, f"must be > low = {low}")
        return Parameter(low=low, high=high, **kwargs)
    if dist == "normal":
        std = num("std")
        if std <= 0:
            raise SweepError(source, f"{field}.std", std, "must be > 0")
        mean = num("mean", required=False)
        if mean is None:
            mean = 0.0 if relative else float(base)
        if "low" not in spec or "high" not in spec:
            missing = "low" if "low" not in spec else "high"
            raise SweepError(source, f"{field}.{missing}", None, "a normal needs both bounds, "
                             "low and high (it is truncated to them)")
        low, high = num("low"), num("high")
        if not low <= mean <= high or not low < high:
            raise SweepError(source, f"{field}.high" if low < high else f"{field}.low",
                             high if low < high else low,
                             f"need low < high with low <= mean = {mean} <= high")
        return Parameter(low=low, high=high, mean=mean, std=std, **kwargs)
    if dist == "choice":
        values = spec.get("values")
        if not isinstance(values, list) or not values:
            raise SweepError(source, f"{field}.values", values, "must be a non-empty list")
        if relative and not all(_number(v) for v in values):
            raise SweepError(source, f"{field}.values", values, "must be numbers (fractions "
                             "of the base value) when relative")
        weights = spec.get("weights")
        if weights is not None:
            if (not isinstance(weights, list) or len(weights) != len(values)
                    or not all(_number(w) and w >= 0 for w in weights) or sum(weights) <= 0):
                raise SweepError(source, f"{field}.weights", weights, f"must be {len(values)} "
                                 "numbers >= 0, not all 0")
            weights = tuple(float(w) for w in weights)
        return Parameter(values=tuple(values), weights=weights, **kwargs)
    # grid
    if "values" in spec:
        if any(k in spec for k in ("low", "high", "count")):
            raise SweepError(source, f"{field}.values", spec["values"], "give either values or "
                             "low, high and count")
        values = spec["values"]
        if not isinstance(values, list) or not values:
            raise SweepError(source, f"{field}.values", values, "must be a non-empty list")
        if relative and not all(_number(v) for v in values):
            raise SweepError(source, f"{field}.values", values, "must be numbers (fractions "
                             "of the base value) when relative")
        return Parameter(values=tuple(values), **kwargs)
    if not numeric:
        raise SweepError(source, f"{field}.values", None, f"'{key}' is not a number field: "
                         "list its values")
    low, high = num("low"), num("high")
    count = spec.get("count")
    if not (isinstance(count, int) and not isinstance(count, bool) and 1 <= count <= 10_000):
        raise SweepError(source, f"{field}.count", count, "must be a whole number in [1, 10000]")
    if count > 1 and not low < high:
        raise SweepError(source, f"{field}.high", high, f"must be > low = {low}")
    return Parameter(values=tuple(np.linspace(low, high, count).tolist()), low=low, high=high,
                     **kwargs)


def _controllers(value, source: str) -> tuple[str, ...]:
    from hpm.diagrams.registry import controller_name, controllers

    known = controllers()
    if value is None:
        return known
    if not isinstance(value, list) or not value:
        raise SweepError(source, "controllers", value, f"must be a non-empty list of "
                         f"{list(known)} (or their aliases)")
    names = []
    for k, item in enumerate(value):
        try:
            names.append(controller_name(str(item)))
        except ValueError:
            raise SweepError(source, f"controllers[{k}]", item, f"must be one of "
                             f"{list(known)} or their aliases") from None
    if len(set(names)) != len(names):
        raise SweepError(source, "controllers", value, "lists a controller twice")
    return tuple(names)


def _trajectories(value, here: Path, source: str):
    from hpm.systems.trajectories import TrajectoryError, load_waypoints

    if not isinstance(value, list) or not value:
        raise SweepError(source, "trajectories", value, "must be a non-empty list of 1, 2 or "
                         "waypoint files")
    out = []
    for k, item in enumerate(value):
        field = f"trajectories[{k}]"
        if item in (1, 2, "1", "2") and not isinstance(item, bool):
            out.append((str(item), int(item)))
            continue
        if not isinstance(item, str) or not item.endswith((".yaml", ".yml")):
            raise SweepError(source, field, item, "must be 1, 2 or a waypoint file *.yaml")
        path = here / item if (here / item).is_file() else Path(item)
        if not path.is_file():
            raise SweepError(source, field, item, "no such file (paths are relative to the "
                             "sweep file)")
        try:
            trajectory = load_waypoints(path)
        except TrajectoryError as err:
            raise SweepError(source, field, item, f"not a usable waypoint file ({err})") from None
        out.append((path.stem, trajectory))
    labels = [label for label, _ in out]
    if len(set(labels)) != len(labels):
        raise SweepError(source, "trajectories", value, "lists a trajectory twice")
    return tuple(out)
