"""Measured run logs as fit targets: what a rig's computer records at every
sample, the desired and measured leg lengths and the valve commands.

A targets file names its logs under ``logs``::

    logs:
      noise:
        stroke_mm: 0.05          # sd of each stroke reading's noise [mm]
        command_V: 0.02          # optional: the commands are residuals too
        source: the potentiometers' data sheet
      runs:
        - file: logs/a_1.csv     # a CSV whose '# key: value' lines name the run
        - file: runs/b_2/log.csv # a run folder's log: its metrics.json names it
        - {file: my.csv, rig: paper, controller: a, trajectory: 1}

A log's columns are a run log's (``log.csv`` of ``hpm simulate``): ``t_s``
and, per leg i, ``l{i}_ref_m`` (desired) and ``l{i}_meas_m`` (the reading,
as the controller holds it: the row of t_k holds the reading of the sample
before), and ``u{i}_cmd_V`` (the controller's command) when the commands
are fitted; other columns are ignored. The rows are the controller's samples,
from t = 0 at the rig's sample period.

A fitted log gives a residual per sample and leg, ``(model - measured) /
sd`` of the reading (and of the command), the model run on the log's
trajectory for the log's length. Each log also gives its legs' IAE (eq. 31
on the readings): a held-out log's IAE is predicted, its interval with the
spread the sensor noise gives a measured IAE.
"""

from __future__ import annotations

import dataclasses as dc
import hashlib
import math
from pathlib import Path

import numpy as np

from hpm.plant.errors import excerpt

from ..errors import RunFormatError, TargetsError
from .reading import check_keys, controller_name_of, is_number, short_name, text

__all__ = ["MeasuredLog", "load_logs", "reading_iae", "noisy_iae", "noisy_iae_sd",
           "STROKE_SD_MM", "COMMAND_SD_V", "MAX_LOGS"]

_LOGS_KEYS = ("noise", "runs")
_NOISE_KEYS = ("stroke_mm", "command_V", "source")
_RUN_KEYS = ("file", "rig", "controller", "trajectory", "source")
_HEADER_KEYS = ("rig", "controller", "trajectory", "source")
# The sd a log's noise may state: above a resolution no sensor has, below
# a tenth of a leg's stroke.
STROKE_SD_MM = (1e-4, 40.0)
COMMAND_SD_V = (1e-5, 5.0)
MAX_LOGS = 200
# Sample times may differ from k T by rounding in the log's digits.
_PERIOD_TOLERANCE = 1e-6


@dc.dataclass(frozen=True, eq=False)
class MeasuredLog:
    """One measured run: rows t_0 .. t_N at the rig's sample period."""

    file: str
    rig: str
    controller: str
    trajectory: str
    t: np.ndarray                  # (rows,) [s]
    ref: np.ndarray                # (rows, legs) [m]
    reading: np.ndarray            # (rows, legs) [m]
    command: np.ndarray | None     # (rows, legs) [V], None when not fitted
    stroke_sd_m: float
    command_sd_V: float | None
    source: str = ""
    # The rig's sample period [s]: row k is at k times it.
    period_s: float = 0.01

    @property
    def run(self) -> tuple[str, str]:
        return (self.controller, self.trajectory)

    @property
    def label(self) -> str:
        return f"{short_name(self.controller)}{self.trajectory}"

    @property
    def legs(self) -> int:
        return self.ref.shape[1]

    @property
    def duration_s(self) -> float:
        """The last row's sample time, N T: the model runs this long."""
        return (len(self.t) - 1) * self.period_s

    @property
    def residual_count(self) -> int:
        per = 2 if self.command is not None else 1
        return per * (len(self.t) - 1) * self.legs

    def iae_mm_s(self) -> np.ndarray:
        """eq. 31 on the measured readings, per leg [mm s]."""
        return reading_iae(self.ref, self.reading, self.period_s)

    def iae_sd_mm_s(self) -> np.ndarray:
        """Per leg, the sd the readings' noise gives the measured IAE [mm s]."""
        return noisy_iae_sd(self.ref, self.reading, self.period_s, self.stroke_sd_m)

    def digest(self) -> str:
        h = hashlib.sha256()
        for part in (self.t, self.ref, self.reading,
                     np.zeros(0) if self.command is None else self.command):
            h.update(np.ascontiguousarray(part, float).tobytes())
        h.update(repr((self.rig, self.controller, self.trajectory, self.stroke_sd_m,
                       self.command_sd_V)).encode())
        return h.hexdigest()

    def reading_residuals(self, reading) -> np.ndarray:
        """``(model - measured) / sd`` of the readings of rows 1..N (row 0 is
        the start both share), (N, legs)."""
        return (np.asarray(reading)[1:] - self.reading[1:]) / self.stroke_sd_m

    def command_residuals(self, command) -> np.ndarray:
        """As :meth:`reading_residuals`, of the commands (when they are fitted)."""
        return (np.asarray(command)[1:] - self.command[1:]) / self.command_sd_V

    def residuals(self, reading, command=None) -> np.ndarray:
        """The fit's residuals of this log: readings then commands, leg by leg."""
        parts = [self.reading_residuals(reading).T.ravel()]
        if self.command is not None:
            parts.append(self.command_residuals(command).T.ravel())
        return np.concatenate(parts)


def reading_iae(ref, reading, period: float) -> np.ndarray:
    """eq. 31 on readings over rows t_0 .. t_N: ``sum_{k=1..N-1} |ref_k -
    y_k| T`` [mm s] per leg, ``y_k`` the reading taken at t_k, which row
    k + 1 holds (a row holds the reading of the sample before)."""
    ref, reading = np.asarray(ref, float), np.asarray(reading, float)
    return np.abs(ref[1:-1] - reading[2:]).sum(axis=0) * period * 1e3


def _expected_abs(e, sd: float):
    """E|e + n| and Var|e + n| for n ~ N(0, sd^2)."""
    from scipy.special import erf

    mean = sd * math.sqrt(2.0 / math.pi) * np.exp(-0.5 * (e / sd) ** 2) \
        + e * erf(e / (sd * math.sqrt(2.0)))
    return mean, np.maximum(e ** 2 + sd ** 2 - mean ** 2, 0.0)


def noisy_iae(ref, reading, period: float, sd_m: float) -> np.ndarray:
    """The IAE a log of these noise-free readings gives, expected over
    readings noise of sd ``sd_m`` [m] (eq. 31 on each |error + noise|)."""
    ref, reading = np.asarray(ref, float), np.asarray(reading, float)
    mean, _ = _expected_abs(ref[1:-1] - reading[2:], sd_m)
    return mean.sum(axis=0) * period * 1e3


def noisy_iae_sd(ref, reading, period: float, sd_m: float) -> np.ndarray:
    """The sd of that IAE over the noise (independent samples)."""
    ref, reading = np.asarray(ref, float), np.asarray(reading, float)
    _, var = _expected_abs(ref[1:-1] - reading[2:], sd_m)
    return np.sqrt(var.sum(axis=0)) * period * 1e3


def _noise(entry, source: str) -> tuple[float, float | None, str]:
    field = "logs.noise"
    if entry is None:
        raise TargetsError(source, field, None, "missing; give stroke_mm, the sd of the "
                           "stroke readings' noise [mm] (and command_V to fit the commands)")
    check_keys(entry, _NOISE_KEYS, source, field)
    values = []
    for key, bounds, unit, scale in (("stroke_mm", STROKE_SD_MM, "mm", 1e-3),
                                     ("command_V", COMMAND_SD_V, "V", 1.0)):
        v = entry.get(key)
        if v is None and key == "command_V":
            values.append(None)
            continue
        low, high = bounds
        if not is_number(v) or not low <= v <= high:
            raise TargetsError(source, f"{field}.{key}", v, f"the noise's sd [{unit}] must be "
                               f"a finite number in [{low:g}, {high:g}]")
        values.append(float(v) * scale)
    return values[0], values[1], text(entry.get("source", ""), source, f"{field}.source")


def load_logs(entry, source: str, here: Path, trajectory_label) -> list[MeasuredLog]:
    """The ``logs`` section of a targets file, each log read and checked.

    ``trajectory_label(value, source, field, here, scenario)`` gives the label of
    the trajectory a log names (as the targets file's IAE entries name
    theirs, or a motion placed on the log's rig ``scenario``; a file
    relative to the log's folder ``here``), raising
    :class:`TargetsError`. Each problem raises :class:`TargetsError`
    naming the log file and the column or field."""
    check_keys(entry, _LOGS_KEYS, source, "logs")
    stroke_sd, command_sd, _ = _noise(entry.get("noise"), source)
    runs = entry.get("runs")
    if not isinstance(runs, list) or not 1 <= len(runs) <= MAX_LOGS:
        raise TargetsError(source, "logs.runs", excerpt(repr(runs), 60), f"must be a list of "
                           f"1 to {MAX_LOGS} logs, each {{file: PATH}}")
    logs, seen = [], {}
    for k, run in enumerate(runs):
        where = f"logs.runs[{k}]"
        if isinstance(run, str):
            run = {"file": run}
        check_keys(run, _RUN_KEYS, source, where)
        log = _load_log(run, source, where, here, trajectory_label, stroke_sd, command_sd)
        if log.run in seen:
            raise TargetsError(source, where, log.file, f"logs the same run ({log.label}) as "
                               f"{seen[log.run]}")
        seen[log.run] = where
        logs.append(log)
    return logs


def _identity(run: dict, path: Path, source: str, where: str) -> tuple:
    """What names the run (the entry, the log's own '# key: value' lines or
    its run folder's metrics.json), the log's header and rows."""
    from ..run.folder import read_log_table

    try:
        meta, header, data = read_log_table(path)
    except RunFormatError as err:
        raise TargetsError(source, f"{where}.file", str(path), f"cannot be read: {err}") \
            from None
    for key in meta:
        if key not in _HEADER_KEYS:
            raise TargetsError(str(path), f"header '# {key}'", meta[key], f"unknown; a log's "
                               f"header names {list(_HEADER_KEYS)}")
    named = dict(meta)
    origin = {key: (str(path), key) for key in meta}
    folder_metrics = path.parent / "metrics.json"
    if path.name == "log.csv" and folder_metrics.exists():
        from ..run.folder import read_run

        try:
            run_log = read_run(path.parent)
        except RunFormatError as err:
            raise TargetsError(source, f"{where}.file", str(path), f"its run folder cannot "
                               f"be read: {err}") from None
        trajectory = run_log.trajectory
        if (path.parent / "trajectory.yaml").exists() and trajectory not in ("1", "2"):
            trajectory = str(path.parent / "trajectory.yaml")
        named.update({"rig": run_log.scenario, "controller": run_log.controller,
                      "trajectory": trajectory})
        origin.update({k: (str(folder_metrics), k) for k in ("rig", "controller", "trajectory")})
    for key in ("rig", "controller", "trajectory"):
        if key in run:
            named[key] = run[key]
            origin[key] = (source, f"{where}.{key}")
        if key not in named:
            raise TargetsError(str(path), f"header '# {key}'", None, f"missing; a log names "
                               f"its rig, controller and trajectory ('# {key}: ...' before "
                               f"the columns, or {key} in {where} of {source})")
    return named, origin, header, data


def _rig(name, path: Path, source: str, field: str):
    """The scenario a log's rig names (a shipped scenario, or a file
    relative to the log's folder)."""
    from hpm.plant.errors import ScenarioError
    from hpm.plant.scenario import load_scenario

    if not isinstance(name, str) or not name:
        raise TargetsError(source, field, name, "must name a scenario: a shipped one "
                           "(paper, realistic, hexapod) or a scenario file")
    beside = path.parent / name
    try:
        return load_scenario(beside if name.endswith((".yaml", ".yml")) and beside.is_file()
                             else name)
    except (ScenarioError, OSError):
        from hpm import data_path

        shipped = sorted(p.stem for p in data_path("scenarios").glob("*.yaml"))
        raise TargetsError(source, field, name, f"no such rig; must be a shipped scenario "
                           f"{shipped} or a scenario file") from None


def _columns(path: Path, header: list, data: np.ndarray, templates) -> np.ndarray:
    """The columns ``template.format(i)`` for legs 1..N, checked finite."""
    legs = 0
    while f"l{legs + 1}_ref_m" in header:
        legs += 1
    if legs == 0:
        raise TargetsError(str(path), "column l1_ref_m", None, "missing; a log has t_s, "
                           "l{i}_ref_m and l{i}_meas_m per leg i")
    out = []
    for template in templates:
        block = []
        for i in range(1, legs + 1):
            name = template.format(i=i)
            if name not in header:
                raise TargetsError(str(path), f"column {name}", None, f"missing; the log has "
                                   f"{legs} legs (l1_ref_m .. l{legs}_ref_m)")
            block.append(_finite(path, name, data[:, header.index(name)]))
        out.append(np.column_stack(block))
    return out


def _finite(path: Path, name: str, column: np.ndarray) -> np.ndarray:
    bad = np.flatnonzero(~np.isfinite(column))
    if bad.size:
        raise TargetsError(str(path), f"column {name}, row {bad[0] + 1}", float(column[bad[0]]),
                           "must be a finite number")
    return column


def _load_log(run, source, where, here, trajectory_label, stroke_sd, command_sd):
    if "file" not in run:
        raise TargetsError(source, f"{where}.file", None, "missing; name the log file")
    file = run["file"]
    if not isinstance(file, str) or not file:
        raise TargetsError(source, f"{where}.file", file, "must be a path (relative to the "
                           "targets file)")
    path = Path(file) if Path(file).is_absolute() else here / file
    if not path.is_file():
        raise TargetsError(source, f"{where}.file", file, "no such log file (paths are "
                           "relative to the targets file)")
    named, origin, header, data = _identity(run, path, source, where)
    repeated = sorted({c for c in header if header.count(c) > 1})
    if repeated:
        raise TargetsError(str(path), f"column {repeated[0]}", "given twice", "each column "
                           "once")
    controller = controller_name_of(named["controller"], *origin["controller"])
    scenario = _rig(named["rig"], path, *origin["rig"])
    trajectory = trajectory_label(named["trajectory"], *origin["trajectory"], path.parent,
                                  scenario)
    if "t_s" not in header:
        raise TargetsError(str(path), "column t_s", None, "missing; a log's first column is "
                           "the sample time t_s [s]")
    if len(data) < 3:
        raise TargetsError(str(path), "rows", len(data), "a log needs 3 rows at least")
    t = _finite(path, "t_s", data[:, header.index("t_s")])
    period = scenario.rig.sensors.sample_period_s
    # each t_k within the tolerance of k T (a drifting clock too)
    off = np.flatnonzero(np.abs(t - period * np.arange(len(t))) > _PERIOD_TOLERANCE)
    if off.size:
        k = int(off[0])
        value = f"t = {t[k]:.9g} s" if k == 0 else f"t = {t[k]:.9g} s after {t[k - 1]:.9g} s"
        raise TargetsError(str(path), f"column t_s, row {k + 1}", value, f"wrong sample "
                           f"period: rig '{named['rig']}' samples every {period:g} s from t = 0")
    templates = ["l{i}_ref_m", "l{i}_meas_m"] + (["u{i}_cmd_V"] if command_sd else [])
    columns = _columns(path, header, data, templates)
    if columns[0].shape[1] != scenario.rig.legs:
        raise TargetsError(str(path), "columns l{i}_ref_m", columns[0].shape[1],
                           f"rig '{named['rig']}' has {scenario.rig.legs} legs")
    return MeasuredLog(str(path), scenario.name, controller, trajectory, t,
                       columns[0], columns[1], columns[2] if command_sd else None,
                       stroke_sd, command_sd,
                       text(run.get("source", named.get("source", "")), source,
                            f"{where}.source"), period_s=float(period))
