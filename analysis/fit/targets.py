"""Targets files: what was measured, for ``hpm fit`` to match.

A targets file (``targets/paper_table3.yaml``) holds measured IAE values
(eq. 31, per trajectory, controller and cylinder, mm s), optionally the
calibrated valve constants (Section 5.2, eq. 30) and relations between
IAE values that a text states without numbers (the lost Table 4)::

    name: my_rig
    iae:
      - {trajectory: 1, controller: a, cylinder: 1, iae_mm_s: 41.06}
    integrates: reading            # or true_stroke; per entry too
    calibration:
      k1_V_per_mm_s: [0.0206, 0.0191, 0.0202]
      k2_V_per_N: [0.0470, 0.0314, 0.0314]
    relations:
      - name: force_helps_cylinder_1
        numerator: {trajectory: 1, controller: d, cylinder: 1}
        denominator: {trajectory: 1, controller: c, cylinder: 1}
        below: 0.8                 # or above, or about with tolerance

An IAE integrates, by default, the rig's own stroke readings (``reading``:
e_k = l_ref(t_k) minus the reading taken at t_k, as a rig's stroke sensors
give it); ``true_stroke`` integrates the true stroke, which only a model
knows. The ratios of IAE values of one cylinder between controllers (b/a)
and between trajectories (2/1) do not depend on the run length to first
order: :func:`duration_free_ratios` gives them.

The file is checked whole before anything runs; each problem raises
:class:`~hpm.analysis.errors.TargetsError` naming the file, the field, the
value and what is allowed.
"""

from __future__ import annotations

import dataclasses as dc
import math
from pathlib import Path

from hpm.plant.ranges import field_range
from hpm.plant.scenario import check_name
from hpm.systems.trajectories import (TrajectoryError, WaypointFileError, as_plain_data,
                                      resolve_trajectory)

from ..errors import TargetsError
from .reading import (MEASURED_IAE_MM_S, RATIO_BOUNDS, TARGETS_DIR, check_keys,
                      controller_name_of, is_number, positive, read_document,
                      resolve_targets_path, short_name, text)

__all__ = [
    "Target",
    "Relation",
    "Targets",
    "TARGETS_DIR",
    "load_targets",
    "select_targets",
    "resolve_targets_path",
    "Ratio",
    "duration_free_ratios",
    "READING",
    "TRUE_STROKE",
]

_TARGET_KEYS = ("name", "description", "source", "integrates", "iae", "calibration",
                "relations", "measurement_error", "logs")
_ERROR_KEYS = ("log_sd", "ensemble", "source")
# The measurement error's sd in log and the ensemble's size a file may ask for.
LOG_SD_BOUNDS = (0.001, 2.0)
ENSEMBLE_BOUNDS = (0, 100000)
_IAE_KEYS = ("trajectory", "controller", "cylinder", "iae_mm_s", "integrates", "source")
_CALIBRATION_KEYS = ("k1_V_per_mm_s", "k2_V_per_N", "source")
_RELATION_KEYS = ("name", "numerator", "denominator", "below", "above", "about", "tolerance",
                  "source")
_TERM_KEYS = ("trajectory", "controller", "cylinder")
CYLINDERS = (1, 2, 3)
# Selection words of --fit-on besides controllers and trajectories.
ALL, CALIBRATION, RELATIONS = "all", "calibration", "relations"
# What an IAE target integrates (eq. 31): the rig's own stroke readings,
# e_k = l_ref(t_k) - the reading taken at t_k, as the paper's stroke sensors
# gave it (the default), or the true stroke the model alone knows.
READING, TRUE_STROKE = "reading", "true_stroke"
METRICS = (READING, TRUE_STROKE)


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
    # What an IAE integrates: READING or TRUE_STROKE ("" for a constant).
    metric: str = ""
    # An IAE of a measured log (its label, ``a1``): the model's is that of its
    # readings with the log's noise, whose spread is ``noise_sd`` of the
    # value, in log.
    log: str = ""
    noise_sd: float = 0.0

    @property
    def label(self) -> str:
        if self.kind == "iae":
            return f"{short_name(self.controller)}{self.trajectory}.{self.cylinder}"
        return f"{self.kind}.{self.cylinder}"

    @property
    def run(self) -> tuple[str, str] | None:
        """The (controller, trajectory) run it is read from; None for a constant."""
        return (self.controller, self.trajectory) if self.kind == "iae" else None

    @property
    def unit(self) -> str:
        return {"iae": "mm s", "k1": "V/(mm/s)", "k2": "V/N"}[self.kind]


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
            return f"{short_name(controller)}{trajectory}.{cyl}"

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
    # The measurement-error model: each measured value is the model's times
    # exp(eps), eps ~ N(0, log_sd^2); and how many rigs the fit's ensemble
    # draws under it (0: none).
    log_sd: float = 0.1
    ensemble: int = 0
    error_source: str = ""
    # Measured run logs (hpm.analysis.fit.logs.MeasuredLog), by label.
    logs: tuple = ()

    @property
    def runs(self) -> set:
        """Every (controller, trajectory) run the targets and relations read."""
        runs = {t.run for t in self.values if t.run is not None}
        for relation in self.relations:
            runs |= relation.runs
        return runs

    def terms(self) -> list[str]:
        """The words ``--fit-on`` accepts for these targets."""
        controllers = sorted({short_name(t.controller) for t in self.values if t.kind == "iae"})
        trajectories = sorted({t.trajectory for t in self.values if t.kind == "iae"})
        words = [ALL] + controllers + trajectories
        if any(t.kind != "iae" for t in self.values):
            words.append(CALIBRATION)
        if self.relations:
            words.append(RELATIONS)
        return words


@dc.dataclass(frozen=True)
class Ratio:
    """``numerator / denominator`` of two IAE targets of one cylinder: the
    same trajectory under two controllers, or the same controller on two
    trajectories. IAE grows about in proportion to the run length, a ratio
    does not."""

    numerator: Target
    denominator: Target

    @property
    def label(self) -> str:
        return f"{self.numerator.label}/{self.denominator.label}"

    @property
    def value(self) -> float:
        return self.numerator.value / self.denominator.value

    def fitted(self, fitted: set) -> bool:
        return self.numerator in fitted and self.denominator in fitted


def duration_free_ratios(values) -> list[Ratio]:
    """For each cylinder, every other controller's IAE over the first
    controller's on the same trajectory (b/a), then every other trajectory's
    over the first trajectory's under the same controller (2/1); orders are
    those of the targets file."""
    iae = [t for t in values if t.kind == "iae"]
    controllers = list(dict.fromkeys(t.controller for t in iae))
    trajectories = list(dict.fromkeys(t.trajectory for t in iae))
    at = {(t.controller, t.trajectory, t.cylinder): t for t in iae}
    cylinders = sorted({t.cylinder for t in iae})
    ratios = []
    for trajectory in trajectories:
        for controller in controllers[1:]:
            for cylinder in cylinders:
                num = at.get((controller, trajectory, cylinder))
                den = at.get((controllers[0], trajectory, cylinder))
                if num is not None and den is not None:
                    ratios.append(Ratio(num, den))
    for controller in controllers:
        for trajectory in trajectories[1:]:
            for cylinder in cylinders:
                num = at.get((controller, trajectory, cylinder))
                den = at.get((controller, trajectories[0], cylinder))
                if num is not None and den is not None:
                    ratios.append(Ratio(num, den))
    return ratios


def _trajectory(value, source: str, field: str, here: Path, known: dict,
                scenario=None) -> str:
    """The label of the trajectory ``value`` names, kept in ``known`` (the
    paper's as its number, plain data for the workers). With ``scenario``
    (a log's rig) also a motion, placed on that rig."""
    if scenario is not None:
        from hpm.systems.motions import resolve_path

        try:
            trajectory = resolve_path(value, scenario, here=here, field=field)
        except WaypointFileError:
            raise
        except TrajectoryError as err:
            raise TargetsError(source, field, value, f"unknown trajectory; {err.allowed}") \
                from None
        return _keep(trajectory, known)
    paper = not isinstance(value, bool) and value in (1, 2, "1", "2")
    if not paper and not (isinstance(value, str) and value.endswith((".yaml", ".yml"))):
        raise TargetsError(source, field, value, "unknown trajectory; must be 1, 2 or a "
                           "waypoint file *.yaml")
    try:
        trajectory = resolve_trajectory(value, here=here, field=field)
    except WaypointFileError:  # names the waypoint file and its field itself
        raise
    except TrajectoryError as err:
        if not paper and not (here / value).exists() and not Path(value).exists():
            raise TargetsError(source, field, value, "unknown trajectory: no such waypoint "
                               "file (paths are relative to the targets file)") from None
        raise TargetsError(source, field, value, f"not a usable waypoint file ({err})") from None
    return _keep(trajectory, known)


def _keep(trajectory, known: dict) -> str:
    """``trajectory``'s label in ``known``: its name, or its name with a
    number when another path already has that name (two logs' waypoint
    files named alike, every run folder's ``trajectory.yaml``)."""
    import pickle

    data = as_plain_data(trajectory)
    label, k = trajectory.name, 1
    while label in known and pickle.dumps(known[label]) != pickle.dumps(data):
        k += 1
        label = f"{trajectory.name}_{k}"
    known[label] = data
    return label


def _valve_bounds(key: str) -> tuple:
    """The range of the valve's own constant ``key`` (``k1_V_per_mm_s``): a
    calibrated one is a measurement of it."""
    from hpm.plant.parameters import Valve

    rng = field_range(next(f for f in dc.fields(Valve) if f.name == key))
    return rng.low, rng.high


def _cylinder(value, source: str, field: str, many: bool = False) -> tuple:
    items = value if (many and isinstance(value, list)) else [value]
    if not items or not all(isinstance(c, int) and not isinstance(c, bool) and c in CYLINDERS
                            for c in items) or len(set(items)) != len(items):
        allowed = "cylinder out of range; must be 1, 2 or 3" + (
            " or a list of them" if many else "")
        raise TargetsError(source, field, value, allowed)
    return tuple(items)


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
    doc = read_document(path, "targets")
    check_keys(doc, _TARGET_KEYS, source, "document")
    here = path.parent
    name = check_name(doc.get("name", path.stem), source, error=TargetsError)
    description = text(doc.get("description", ""), source, "description")
    top_source = text(doc.get("source", ""), source, "source")
    trajectories: dict = {}
    metric = _metric(doc.get("integrates", READING), source, "integrates")
    values = _iae_values(doc.get("iae", []), source, here, trajectories, metric)
    logs = []
    if doc.get("logs") is not None:
        from .logs import load_logs

        logs = load_logs(doc["logs"], source, here, lambda value, where, field, folder, rig:
                         _trajectory(value, where, field, folder, trajectories, rig))
        values += _log_values(logs, values, source)
    values += _calibration_values(doc.get("calibration"), source)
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
                           "log, calibrated constant or relation")
    log_sd, ensemble, error_source = _measurement_error(doc.get("measurement_error"), source)
    return Targets(name=name, source=source, description=description or top_source,
                   values=tuple(values), relations=tuple(relations),
                   trajectories=trajectories, log_sd=log_sd, ensemble=ensemble,
                   error_source=error_source, logs=tuple(logs))


def _measurement_error(entry, source: str) -> tuple:
    """``(log_sd, ensemble, source)`` of the ``measurement_error`` entry."""
    if entry is None:
        return 0.1, 0, ""
    check_keys(entry, _ERROR_KEYS, source, "measurement_error")
    log_sd = positive(entry.get("log_sd", 0.1), source, "measurement_error.log_sd",
                      "the measurement error's sd in log", LOG_SD_BOUNDS)
    members = entry.get("ensemble", 0)
    low, high = ENSEMBLE_BOUNDS
    if not isinstance(members, int) or isinstance(members, bool) or not low <= members <= high:
        raise TargetsError(source, "measurement_error.ensemble", members, f"must be a whole "
                           f"number of rigs in [{low}, {high}]")
    return log_sd, members, text(entry.get("source", ""), source, "measurement_error.source")


def _metric(value, source: str, field: str) -> str:
    if value not in METRICS:
        raise TargetsError(source, field, value, f"unknown; must be one of {list(METRICS)}")
    return value


def _iae_values(iae, source: str, here: Path, trajectories: dict,
                metric: str = READING) -> list[Target]:
    """The ``iae`` entries, each a measured IAE of one cylinder in one run."""
    if not isinstance(iae, list):
        raise TargetsError(source, "iae", iae, "must be a list of {trajectory, controller, "
                           "cylinder, iae_mm_s} entries")
    values, seen = [], {}
    for k, entry in enumerate(iae):
        where = f"iae[{k}]"
        check_keys(entry, _IAE_KEYS, source, where)
        for required in ("trajectory", "controller", "cylinder", "iae_mm_s"):
            if required not in entry:
                raise TargetsError(source, f"{where}.{required}", None, "missing; each entry "
                                   "needs trajectory, controller, cylinder and iae_mm_s")
        trajectory = _trajectory(entry["trajectory"], source, f"{where}.trajectory", here,
                                 trajectories)
        controller = controller_name_of(entry["controller"], source, f"{where}.controller")
        (cylinder,) = _cylinder(entry["cylinder"], source, f"{where}.cylinder")
        value = positive(entry["iae_mm_s"], source, f"{where}.iae_mm_s", "an IAE [mm s]",
                         MEASURED_IAE_MM_S)
        key = ("iae", controller, trajectory, cylinder)
        if key in seen:
            raise TargetsError(source, where, entry, f"gives the same value as {seen[key]}")
        seen[key] = where
        values.append(Target("iae", controller, trajectory, cylinder, value,
                             text(entry.get("source", ""), source, f"{where}.source"),
                             _metric(entry.get("integrates", metric), source,
                                     f"{where}.integrates")))
    return values


def _log_values(logs, given, source: str) -> list[Target]:
    """Each log's legs' IAE (eq. 31 on its readings), as targets read from it."""
    taken = {(t.controller, t.trajectory, t.cylinder) for t in given}
    values = []
    for log in logs:
        iae, sd = log.iae_mm_s(), log.iae_sd_mm_s()
        for i, (value, spread) in enumerate(zip(iae, sd)):
            if (log.controller, log.trajectory, i + 1) in taken:
                raise TargetsError(source, "logs", log.file, f"gives the IAE of {log.label}."
                                   f"{i + 1}, which an iae entry gives too")
            value = max(float(value), MEASURED_IAE_MM_S[0])
            values.append(Target("iae", log.controller, log.trajectory, i + 1, value,
                                 log.file, READING, log=log.label,
                                 noise_sd=float(spread) / value))
    return values


def _calibration_values(calibration, source: str) -> list[Target]:
    """The calibrated constants ``k1``, ``k2`` of the ``calibration`` entry."""
    if calibration is None:
        return []
    check_keys(calibration, _CALIBRATION_KEYS, source, "calibration")
    cal_source = text(calibration.get("source", ""), source, "calibration.source")
    values = []
    for kind, key in (("k1", "k1_V_per_mm_s"), ("k2", "k2_V_per_N")):
        given = calibration.get(key)
        if given is None:
            continue
        field = f"calibration.{key}"
        if not isinstance(given, list) or len(given) != 3:
            raise TargetsError(source, field, given, "must be a list of 3 constants, one "
                               "per cylinder")
        for i, v in enumerate(given):
            values.append(Target(kind, "", "", i + 1, positive(
                v, source, f"{field}[{i}]", "a calibrated constant", _valve_bounds(key)),
                cal_source))
    return values


def _relation(entry, source, where, here, trajectories, names) -> Relation:
    check_keys(entry, _RELATION_KEYS, source, where)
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
        check_keys(term, _TERM_KEYS, source, field)
        for required in _TERM_KEYS:
            if required not in term:
                raise TargetsError(source, f"{field}.{required}", None, "missing")
        sides.append((controller_name_of(term["controller"], source, f"{field}.controller"),
                      _trajectory(term["trajectory"], source, f"{field}.trajectory", here,
                                  trajectories),
                      _cylinder(term["cylinder"], source, f"{field}.cylinder", many=True)))
    if sides[0] == sides[1]:
        raise TargetsError(source, where, entry, "bad relation: numerator and denominator "
                           "are the same")
    bounds = {}
    for key in ("below", "above", "about"):
        if key in entry:
            bounds[key] = positive(entry[key], source, f"{where}.{key}", "a ratio",
                                   RATIO_BOUNDS)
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
    if not is_number(tolerance) or not 0 < tolerance < 1:
        raise TargetsError(source, f"{where}.tolerance", tolerance, "must be a relative "
                           "tolerance in (0, 1)")
    return Relation(name, sides[0], sides[1], below=bounds.get("below"),
                    above=bounds.get("above"), about=bounds.get("about"),
                    tolerance=float(tolerance),
                    source=text(entry.get("source", ""), source, f"{where}.source"))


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
    from hpm.diagrams.registry import controller_name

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


