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
    trajectories: [1, 2, my_path.yaml]      # paper numbers, motions or waypoint files
    duration_s: 10.0                # default: the scenario's
    samples: 100
    seed: 0

``relative: true`` draws a fraction ``x`` and sets ``base * (1 + x)``. A
``normal`` is truncated to ``[low, high]``. ``grid`` parameters are crossed
with each other; every other parameter is drawn once per sample, from a
generator seeded by ``(seed, sample)`` alone, so sample ``i`` has the same
values whatever the number of samples, workers or the executor. Each sample
at each grid point runs every controller on every trajectory.

A trajectory is the paper's 1 or 2, a motion (the name of one in
``scenarios/motions``, ``heave``, or a motion file) placed about the base
scenario's home pose, or a waypoint file; the results label it by its name
(``heave``, a file's stem). Any rig runs: ``scenario: hexapod`` with
``trajectories: [heave, roll_yaw, sway]`` (sweeps/hexapod_monte_carlo.yaml).
"""

from __future__ import annotations

import dataclasses as dc
import hashlib
import itertools
import json
import math
import pickle
import typing
from pathlib import Path

import numpy as np

from hpm import data_path
from hpm.plant.errors import ScenarioError, excerpt, summary
from hpm.plant.files import read_yaml_file, resolve_data_file
from hpm.plant.ranges import is_finite_number
from hpm.plant.scenario import (apply_overrides, base_value, check_name, check_override,
                                field_type, is_section, load_scenario_document, parse_key,
                                scenario_from_document, validate_duration)
from hpm.systems.trajectories import (TrajectoryError, WaypointFileError, as_plain_data,
                                      resolve_trajectory)

from ..errors import SweepError
from .results import result_columns

__all__ = ["Parameter", "SweepSpec", "Run", "load_sweep", "resolve_sweep_path",
           "study_scenario", "scenario_key", "DISTRIBUTIONS", "SWEEP_DIR", "UNCERTAINTY_DIR"]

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
# The run list is held in memory (about 0.3 KiB a run) and the results table
# rewritten after each batch; a million runs of 10 s are weeks on 8 cores.
MAX_RUNS = 1_000_000


_number = is_finite_number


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
    # What its results column holds: double, int64, string, bool, list<double>.
    kind: str = "double"

    @property
    def is_grid(self) -> bool:
        return self.distribution == "grid"

    def scenario_value(self, x):
        """The scenario value of ``x``: ``base * (1 + x)`` when relative."""
        return _plain(float(self.base) * (1.0 + float(x)) if self.relative else x)

    def absolute(self, x):
        """:meth:`scenario_value` of ``x``, of the column's kind."""
        value = self.scenario_value(x)
        if self.kind == "double":
            return float(value)
        if self.kind == "list<double>":
            return [float(v) for v in value]
        return value

    def grid_values(self) -> list:
        """The values of a ``grid`` parameter, in order."""
        return [self.absolute(v) for v in self.values]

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
        return self.absolute(x)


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
    # (label, 1 | 2 | WaypointTrajectory | SineMotion placed on the base rig)
    trajectories: tuple[tuple[str, object], ...]
    duration_s: float
    samples: int
    seed: int
    description: str = ""
    # The base rig's legs: the results have one column per leg of each
    # per-leg metric (a rig has one leg per coordinate of its support, which
    # a sweep cannot vary).
    legs: int = 3

    @property
    def grid_size(self) -> int:
        """The number of grid points, counted without building them."""
        return math.prod(len(p.values) for p in self.parameters if p.is_grid)

    @property
    def run_count(self) -> int:
        return self.samples * self.grid_size * len(self.controllers) * len(self.trajectories)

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
            _check_run_count(spec, "--samples", "--samples")
        if duration_s is not None:
            spec = dc.replace(spec, duration_s=_check_duration(
                duration_s, spec.base_scenario(), "--duration", "--duration"))
            _check_paths(spec, "--duration", "--duration")
        return spec

    def base_scenario(self):
        """The base scenario, with the file's ``set``, checked."""
        return scenario_from_document(self.scenario_document, self.scenario_source,
                                      self.scenario_name)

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
    return resolve_data_file(name_or_path, SWEEP_DIR, "sweep", error=SweepError)


def study_scenario(doc: dict, here: Path, source: str, error: type, overrides=()):
    """The base scenario a study file (a sweep, a candidates file) names in
    ``scenario`` (default ``paper``; a path relative to the file, or a name
    in ``scenarios/``), with the file's ``set`` and then ``overrides`` laid
    on it: ``(document, path, scenario)``, the scenario checked. Problems
    raise ``error`` naming ``source``."""
    ref = doc.get("scenario", "paper")
    if not isinstance(ref, str) or not ref:
        raise error(source, "scenario", ref, "must be a scenario name or path")
    try:
        document, path = load_scenario_document(ref, here=here)
    except ScenarioError as err:
        if err.field != "scenario":
            raise
        raise error(source, "scenario", ref, err.allowed) from None
    fixed = doc.get("set", {}) or {}
    if not isinstance(fixed, dict):
        raise error(source, "set", fixed, "must be a mapping of dotted scenario keys to values")
    document = apply_overrides(document or {}, [(str(k), v) for k, v in fixed.items()],
                               f"{source}: set")
    if overrides:
        document = apply_overrides(document, overrides, "--set")
    scenario = scenario_from_document(document, f"{path} (as {source} sets it)", path.stem)
    return document, path, scenario


def _check_samples(value, source, field="samples") -> int:
    if not (isinstance(value, int) and not isinstance(value, bool) and 1 <= value <= MAX_SAMPLES):
        raise SweepError(source, field, value, f"must be a whole number in [1, {MAX_SAMPLES}]")
    return value


def _check_duration(value, scenario, source, field="duration_s") -> float:
    """A run length the base scenario admits (at least one controller
    sample, at most the bound of ``simulation.duration_s``)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise SweepError(source, field, value, "must be a number of seconds")
    try:
        return validate_duration(value, scenario, source)
    except ScenarioError as err:
        raise SweepError(source, field, value, err.allowed) from None


def _check_run_count(spec, source: str, field: str = "samples") -> None:
    """At most :data:`MAX_RUNS` runs, counted before any is built."""
    per_sample = spec.grid_size * len(spec.controllers) * len(spec.trajectories)
    if spec.samples * per_sample > MAX_RUNS:
        raise SweepError(source, field, spec.samples, f"{spec.samples} samples x "
                         f"{per_sample} runs each is more than {MAX_RUNS} runs")


def _check_paths(spec, source: str, field: str = "trajectories") -> None:
    """Each trajectory within the base scenario's workspace for the whole
    run: a path that leaves it would make every run of the sweep fail."""
    from ..run.simulation import check_trajectory

    scenario = spec.base_scenario()
    for k, (label, data) in enumerate(spec.trajectories):
        try:
            check_trajectory(resolve_trajectory(data), scenario, spec.duration_s)
        except TrajectoryError as err:
            where, value = ((f"trajectories[{k}]", label) if field == "trajectories"
                            else (field, spec.duration_s))
            raise SweepError(source, where, value, f"cannot be followed for "
                             f"{spec.duration_s:g} s on the base rig: {err}") from None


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
    InputError
        Naming the file, the field, the value and what is allowed: a
        :class:`~hpm.analysis.errors.SweepError`, or a
        :class:`~hpm.plant.errors.ScenarioError` about the base scenario.
    """
    path = resolve_sweep_path(name_or_path)
    source = str(path)
    doc = read_yaml_file(path, "sweep", error=SweepError)
    _check_keys(doc, source)
    name = check_name(doc.get("name", path.stem), source, error=SweepError)
    description = doc.get("description", "")
    if not isinstance(description, str):
        raise SweepError(source, "description", description, "must be a string")
    base, scenario_path, base_scenario = study_scenario(doc, path.parent, source, SweepError,
                                                        overrides)
    spec = SweepSpec(name=name, source=source, scenario_source=str(scenario_path),
                     scenario_name=base_scenario.name, scenario_document=base,
                     parameters=_parameters(doc, base, path.parent, source,
                                            base_scenario.rig.legs),
                     controllers=_controllers(doc.get("controllers"), source),
                     trajectories=_trajectories(doc.get("trajectories", [1, 2]), path.parent,
                                                source, base_scenario),
                     duration_s=_check_duration(doc.get("duration_s",
                                                        base_scenario.simulation.duration_s),
                                                base_scenario, source),
                     samples=_check_samples(doc.get("samples", 1), source),
                     seed=_check_seed(doc.get("seed", 0), source), description=description,
                     legs=base_scenario.rig.legs)
    _check_run_count(spec, source)
    _check_motions_at_home(spec, source)
    _check_paths(spec, source)
    return spec


def _check_motions_at_home(spec, source: str) -> None:
    """A motion is placed once, about the base scenario's home: a sweep that
    varies the home would run each sample's motion about another pose."""
    from hpm.systems.motions import SineMotion

    varied = [p.key for p in spec.parameters if p.key.startswith("rig.support.home_pose")]
    motions = [label for label, data in spec.trajectories if isinstance(data, SineMotion)]
    if varied and motions:
        raise SweepError(source, "parameters", varied[0],
                         f"cannot vary the home pose beside a motion ('{motions[0]}' is "
                         "placed once, about the base scenario's home); give waypoint files")


def _check_keys(doc, source: str) -> None:
    if not isinstance(doc, dict):
        raise SweepError(source, "document", summary(doc), f"must be a mapping with keys "
                         f"{list(_TOP_KEYS)}")
    for key in doc:
        if key not in _TOP_KEYS:
            raise SweepError(source, str(key), doc[key], f"unknown key; a sweep has "
                             f"{list(_TOP_KEYS)}")


def _check_seed(seed, source: str) -> int:
    if not (isinstance(seed, int) and not isinstance(seed, bool) and 0 <= seed < 2**63):
        raise SweepError(source, "seed", seed, "must be a whole number >= 0")
    return seed


def _parameters(doc: dict, base: dict, here: Path, source: str, legs: int) -> tuple:
    """The uncertainty set's parameters, then the file's own (which replace them)."""
    raw = {}
    uncertainty = doc.get("uncertainty")
    if uncertainty is not None:
        raw.update(_uncertainty_parameters(uncertainty, here, source))
    own = doc.get("parameters", {}) or {}
    if not isinstance(own, dict):
        raise SweepError(source, "parameters", own, "must be a mapping of dotted scenario "
                         "keys to distributions")
    raw.update({str(k): (v, source) for k, v in own.items()})
    for a in raw:
        for b in raw:
            if b.startswith((a + ".", a + "[")):
                raise SweepError(raw[b][1], f"parameters.{b}", raw[b][0], f"lies within "
                                 f"'{a}', which is varied too; vary one or the other")
    return tuple(_parameter(key, spec, base, where, legs) for key, (spec, where) in raw.items())


def _uncertainty_parameters(ref, here: Path, source: str) -> dict:
    if not isinstance(ref, str) or not ref:
        raise SweepError(source, "uncertainty", ref, "must be a name in scenarios/uncertainty/ "
                         "or a path")
    try:
        candidate = resolve_data_file(ref, UNCERTAINTY_DIR, "uncertainty", error=SweepError,
                                      here=here)
    except SweepError as err:
        raise SweepError(source, "uncertainty", ref, err.allowed) from None
    doc = read_yaml_file(candidate, "uncertainty", error=SweepError)
    where = f"{candidate} (as {Path(source).name} uses it)"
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
        raise (error or SweepError)(source, field, key, f"not a scenario key: "
                                    f"'{err.field}' {err.allowed}") from None


class _Settings:
    """One parameter's settings in a sweep file, read with messages naming them."""

    def __init__(self, key: str, spec, source: str):
        self.key, self.spec, self.source = key, spec, source
        self.field = f"parameters.{key}"

    def error(self, name: str, value, allowed: str) -> SweepError:
        return SweepError(self.source, f"{self.field}.{name}" if name else self.field, value,
                          allowed)

    def number(self, name: str, required: bool = True) -> float | None:
        value = self.spec.get(name)
        if value is None and not required:
            return None
        if not _number(value):
            raise self.error(name, value, "must be a finite number")
        return float(value)

    def values(self, relative: bool) -> tuple:
        values = self.spec.get("values")
        if not isinstance(values, list) or not values:
            raise self.error("values", values, "must be a non-empty list")
        if relative and not all(_number(v) for v in values):
            raise self.error("values", values, "must be numbers (fractions of the base value) "
                             "when relative")
        return tuple(values)


def _parameter(key: str, spec, base_document: dict, source: str, legs: int) -> Parameter:
    settings = _Settings(key, spec, source)
    if key in result_columns(legs):
        raise settings.error("", spec, "is the name of a results column; a parameter is a "
                             "dotted scenario key such as rig.friction.coulomb_N")
    base, tp = scenario_key(key, base_document, source, settings.field)
    if is_section(key, source):
        raise settings.error("", spec, f"'{key}' is a section of the scenario; vary one of "
                             "its values (choose a section's kind in 'set')")
    dist, relative, reason = _common(settings, base, tp)
    kwargs = dict(key=key, distribution=dist, base=base, relative=relative, reason=reason)
    parameter = _DISTRIBUTION_READERS[dist](settings, kwargs, tp is float)
    return _checked(settings, parameter, base_document, tp)


def _checked(settings: _Settings, p: Parameter, document: dict, tp) -> Parameter:
    """``p`` with its column's kind, once every value it can take is shown to
    be one the scenario's field admits: its bounds (the field's range is an
    interval) or each value it lists."""
    if p.low is not None:
        ends = [("low", p.low), ("high", p.high)]
    else:
        ends = list({repr(v): ("values", v) for v in p.values}.values())
    values = []
    for name, raw in ends:
        value = p.scenario_value(raw)
        if isinstance(value, float) and not math.isfinite(value):
            raise settings.error(name, raw, f"gives {value!r}; a value must be finite")
        try:
            check_override(document, p.key, value, settings.source)
        except ScenarioError as err:
            given = f"gives {excerpt(value)}, which " if p.relative else ""
            raise settings.error(name, raw, f"{given}the scenario refuses: '{err.field}' "
                                 f"{err.allowed}") from None
        values.append(value)
    return dc.replace(p, kind=_kind(settings, tp, values))


def _kind(settings: _Settings, tp, values) -> str:
    """What the parameter's results column holds (its values have the
    field's type by now): one kind for all, so Parquet can store them."""
    if tp is float:  # a per-cylinder field takes one number or one per cylinder
        lists = [isinstance(v, list) for v in values]
        if any(lists) and not all(lists):
            raise settings.error("values", settings.spec.get("values"), "must be all numbers "
                                 "or all lists of numbers, so that they fit one column")
        return "list<double>" if all(lists) else "double"
    if typing.get_origin(tp) is list:
        (item,) = typing.get_args(tp)
        return "list<int64>" if item is int else "list<double>"
    return {int: "int64", str: "string", bool: "bool"}[tp]


def _common(settings: _Settings, base, tp):
    """The settings every distribution shares, checked: ``(distribution,
    relative, reason)``."""
    spec = settings.spec
    if not isinstance(spec, dict):
        raise settings.error("", spec, "must be a mapping with 'distribution' and its settings")
    for k in spec:
        if k not in _PARAMETER_KEYS:
            raise settings.error(k, spec[k], f"unknown key; a parameter has "
                                 f"{list(_PARAMETER_KEYS)}")
    dist = spec.get("distribution")
    if dist not in DISTRIBUTIONS:
        raise settings.error("distribution", dist, f"must be one of {list(DISTRIBUTIONS)}")
    for k in spec:
        if k not in _ALLOWED[dist] | {"distribution", "relative", "reason"}:
            raise settings.error(k, spec[k], f"does not apply to '{dist}', which takes "
                                 f"{sorted(_ALLOWED[dist])}")
    relative = spec.get("relative", False)
    if not isinstance(relative, bool):
        raise settings.error("relative", relative, "must be true or false")
    reason = spec.get("reason", "")
    if not isinstance(reason, str):
        raise settings.error("reason", reason, "must be a string")
    kind = getattr(tp, "__name__", tp)
    if dist in ("uniform", "normal") and tp is not float:
        raise settings.error("distribution", dist, f"needs a number field; '{settings.key}' "
                             f"is {kind} (use choice or grid)")
    if relative and tp is not float:
        raise settings.error("relative", True, f"needs a number field; '{settings.key}' is "
                             f"{kind}")
    if relative and (not _number(base) or base == 0):
        raise settings.error("relative", True, f"needs a base value that is a number other "
                             f"than 0; the scenario has {base!r}")
    return dist, relative, reason


def _uniform(settings: _Settings, kwargs: dict, numeric: bool) -> Parameter:
    low, high = settings.number("low"), settings.number("high")
    if not low < high:
        raise settings.error("high", high, f"must be > low = {low}")
    if not math.isfinite(high - low):
        raise settings.error("high", high, f"must be within a finite width of low = {low}")
    return Parameter(low=low, high=high, **kwargs)


def _normal(settings: _Settings, kwargs: dict, numeric: bool) -> Parameter:
    spec = settings.spec
    std = settings.number("std")
    if std <= 0:
        raise settings.error("std", std, "must be > 0")
    mean = settings.number("mean", required=False)
    if mean is None:
        mean = 0.0 if kwargs["relative"] else float(kwargs["base"])
    if "low" not in spec or "high" not in spec:
        missing = "low" if "low" not in spec else "high"
        raise settings.error(missing, None, "a normal needs both bounds, low and high (it is "
                             "truncated to them)")
    low, high = settings.number("low"), settings.number("high")
    if not low <= mean <= high or not low < high:
        raise settings.error("high" if low < high else "low", high if low < high else low,
                             f"need low < high with low <= mean = {mean} <= high")
    return Parameter(low=low, high=high, mean=mean, std=std, **kwargs)


def _choice(settings: _Settings, kwargs: dict, numeric: bool) -> Parameter:
    values = settings.values(kwargs["relative"])
    weights = settings.spec.get("weights")
    if weights is not None:
        if (not isinstance(weights, list) or len(weights) != len(values)
                or not all(_number(w) and w >= 0 for w in weights)
                or not 0 < sum(map(float, weights)) < math.inf):
            raise settings.error("weights", weights, f"must be {len(values)} numbers >= 0, "
                                 "not all 0, whose sum is finite")
        weights = tuple(float(w) for w in weights)
    return Parameter(values=values, weights=weights, **kwargs)


def _grid(settings: _Settings, kwargs: dict, numeric: bool) -> Parameter:
    spec = settings.spec
    if "values" in spec:
        if any(k in spec for k in ("low", "high", "count")):
            raise settings.error("values", spec["values"], "give either values or low, high "
                                 "and count")
        return Parameter(values=settings.values(kwargs["relative"]), **kwargs)
    if not numeric:
        raise settings.error("values", None, f"'{settings.key}' is not a number field: list "
                             "its values")
    low, high = settings.number("low"), settings.number("high")
    count = spec.get("count")
    if not (isinstance(count, int) and not isinstance(count, bool) and 1 <= count <= 10_000):
        raise settings.error("count", count, "must be a whole number in [1, 10000]")
    if count > 1 and not low < high:
        raise settings.error("high", high, f"must be > low = {low}")
    if not math.isfinite(high - low):
        raise settings.error("high", high, f"must be within a finite width of low = {low}")
    return Parameter(values=tuple(np.linspace(low, high, count).tolist()), low=low, high=high,
                     **kwargs)


_DISTRIBUTION_READERS = {"uniform": _uniform, "normal": _normal, "choice": _choice,
                         "grid": _grid}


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


def _trajectories(value, here: Path, source: str, scenario):
    """Each trajectory the file lists, resolved as ``hpm simulate
    --trajectory`` resolves it; a motion is placed on the base ``scenario``."""
    from hpm.systems.motions import resolve_path

    if not isinstance(value, list) or not value:
        raise SweepError(source, "trajectories", value, "must be a non-empty list of 1, 2, "
                         "motions or waypoint or motion files")
    out = []
    for k, item in enumerate(value):
        field = f"trajectories[{k}]"
        try:
            trajectory = resolve_path(item, scenario, here=here, field=field)
        except WaypointFileError:  # names the waypoint file and its field itself
            raise
        except TrajectoryError as err:
            raise SweepError(source, field, item, getattr(err, "allowed", str(err))) from None
        out.append((trajectory.name, as_plain_data(trajectory)))
    labels = [label for label, _ in out]
    if len(set(labels)) != len(labels):
        raise SweepError(source, "trajectories", value, "lists a trajectory twice")
    return tuple(out)
