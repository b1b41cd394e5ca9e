"""A fit's one store of evaluations: ``evaluations.parquet`` in its folder.

Three kinds of rows, one table:

- ``calibration``: one rig's eq. 30 calibration (``k1_V_per_mm_s_1..3``,
  ``k2_V_per_N_1..3``), keyed by what the calibration depends on;
- ``run``: one candidate's run of one (controller, trajectory): the IAE on
  the rig's readings (``iae_mm_s_1..N``) and on the true stroke
  (``true_stroke_iae_mm_s_1..N``), the valve saturation and end-stop contact
  per cylinder; the run of a measured log also its readings and commands at
  the log's rows (``series_reading``, ``series_command``: float64 bytes) and
  how far its desired lengths are from the log's (``ref_error_m``);
- ``evaluation``: one candidate as the fit used it (its phase, generation,
  parameters ``p:KEY`` and unit coordinates ``u:KEY``, every fitted and
  computed value ``value:LABEL``, ``true:LABEL``, ``ratio:LABEL``, the
  objective, the seed, the ensemble weight).

The schema's metadata (``hpm_fit``) holds the targets with their measured
values, the parameters, the selection and the fit's state: ``searching``
until the fit is whole, ``complete`` after. A resumed fit reads the
calibrations and runs back and runs nothing twice; a killed one loses at
most what ended in the last :data:`FLUSH_EVERY_S`.
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

from ..errors import FitError
from ..output.files import atomic_path

__all__ = ["EvaluationStore", "read_store", "FLUSH_EVERY_S", "METADATA_KEY", "SEARCHING",
           "COMPLETE"]

FLUSH_EVERY_S = 5.0
METADATA_KEY = b"hpm_fit"
SEARCHING, COMPLETE = "searching", "complete"
_CYL = (1, 2, 3)
_SERIES = ("reading", "command")
_RUN_LISTS = ("iae_mm_s", "true_stroke_iae_mm_s", "saturated_share", "end_stop_contact",
              "max_abs_command_V")
_CONSTANTS = ("k1_V_per_mm_s", "k2_V_per_N")


def _flat_calibration(key: str, item: dict) -> dict:
    row = {"kind": "calibration", "key": key, "status": item["status"],
           "message": item["message"], "wall_time_s": item.get("wall_time_s")}
    constants = item.get("constants") or {}
    for name in _CONSTANTS:
        for i, v in enumerate(constants.get(name) or [None] * len(_CYL), start=1):
            row[f"{name}_{i}"] = None if v is None else float(v)
    row.update({f"p:{k}": v for k, v in item.get("values", {}).items()})
    return row


def _flat_run(key: str, item: dict) -> dict:
    row = {"kind": "run", "key": key, "status": item["status"], "message": item["message"],
           "controller": item.get("controller"), "trajectory": item.get("trajectory"),
           "contour_iae_mm_s": item.get("contour_iae_mm_s"),
           "wall_time_s": item.get("wall_time_s")}
    for name in _RUN_LISTS:
        values = item.get(name)
        if values is None:
            values = item.get("metrics", {}).get(name)
        for i, v in enumerate(values or [None] * len(_CYL), start=1):
            row[f"{name}_{i}"] = None if v is None else (bool(v) if name == "end_stop_contact"
                                                         else float(v))
    if item.get("series"):
        row.update({f"series_{k}": item["series"][k] for k in _SERIES})
        row["ref_error_m"] = item.get("ref_error_m")
    row.update({f"p:{k}": v for k, v in item.get("values", {}).items()})
    return row


def _legs(row: dict, name: str) -> list:
    """``name_1``, ``name_2``, ... of ``row``, as many as it has."""
    out, i = [], 1
    while f"{name}_{i}" in row:
        out.append(row[f"{name}_{i}"])
        i += 1
    return out


def _present(v) -> bool:
    return v is not None and not (isinstance(v, float) and math.isnan(v))


def _values_of(row: dict) -> dict:
    return {k[2:]: v for k, v in row.items() if k.startswith("p:") and _present(v)}


def _calibration_item(row: dict) -> dict:
    constants = None
    given = {n: _legs(row, n) for n in _CONSTANTS}
    if all(v and all(map(_present, v)) for v in given.values()):
        constants = {n: [float(x) for x in v] for n, v in given.items()}
    return {"kind": "calibration", "key": row["key"], "status": row["status"],
            "message": row["message"] or "", "constants": constants,
            "wall_time_s": row.get("wall_time_s"), "values": _values_of(row)}


def _run_item(row: dict) -> dict:
    def column(name):
        return [None if not _present(v) else v for v in _legs(row, name)]

    series = None
    if row.get("series_reading") is not None:
        series = {k: row.get(f"series_{k}") for k in _SERIES}
    return {"kind": "run", "series": series, "ref_error_m": row.get("ref_error_m"), "key": row["key"], "status": row["status"],
            "message": row["message"] or "", "controller": row.get("controller"),
            "trajectory": row.get("trajectory"),
            "iae_mm_s": column("iae_mm_s"),
            "true_stroke_iae_mm_s": column("true_stroke_iae_mm_s"),
            "metrics": {m: column(m) for m in _RUN_LISTS[2:]},
            "contour_iae_mm_s": row.get("contour_iae_mm_s"),
            "wall_time_s": row.get("wall_time_s"), "values": _values_of(row)}


def read_store(path) -> tuple[list[dict], dict]:
    """The rows of ``evaluations.parquet`` (dicts, None where empty) and its metadata."""
    import pyarrow.parquet as pq

    path = Path(path)
    try:
        table = pq.read_table(path)
    except Exception as err:  # pyarrow raises several kinds for a damaged file
        raise FitError(f"{path}: cannot be read ({type(err).__name__}: {err}); remove it or "
                       "run without --resume") from None
    meta = json.loads((table.schema.metadata or {}).get(METADATA_KEY, b"{}"))
    rows = table.to_pylist()
    for row in rows:
        for k, v in row.items():
            if isinstance(v, float) and math.isnan(v):
                row[k] = None
    return rows, meta


class EvaluationStore:
    """Calibrations, runs and evaluations in ``evaluations.parquet`` (``path``
    None: in memory only). ``calibrations`` and ``runs`` map keys to items,
    ``evaluations`` keys to flat rows."""

    def __init__(self, path: Path | None = None):
        self.path = None if path is None else Path(path)
        self.calibrations: dict = {}
        self.runs: dict = {}
        self.evaluations: dict = {}
        self.meta: dict = {}
        self._last_flush = -math.inf
        self._dirty = False
        if self.path is not None and self.path.exists():
            rows, self.meta = read_store(self.path)
            for row in rows:
                if row["kind"] == "calibration":
                    self.calibrations[row["key"]] = _calibration_item(row)
                elif row["kind"] == "run":
                    self.runs[row["key"]] = _run_item(row)
                else:
                    self.evaluations[row["key"]] = row

    def add(self, kind: str, key: str, item: dict) -> None:
        """A calibration or a run that ended."""
        (self.calibrations if kind == "calibration" else self.runs)[key] = {
            "kind": kind, "key": key, **item}
        self._dirty = True
        if time.monotonic() - self._last_flush >= FLUSH_EVERY_S:
            self.flush()

    def record(self, key: str, row: dict) -> None:
        """One evaluation as the fit used it (a replay overwrites its row)."""
        self.evaluations[key] = {"kind": "evaluation", "key": key, **row}
        self._dirty = True

    def set_meta(self, **meta) -> None:
        self.meta.update(meta)
        self._dirty = True

    def rows(self) -> list[dict]:
        rows = [_flat_calibration(k, v) for k, v in self.calibrations.items()]
        rows += [_flat_run(k, v) for k, v in self.runs.items()]
        rows += list(self.evaluations.values())
        return rows

    def flush(self, force: bool = False) -> None:
        """Write the whole table (atomically: whole or the previous one)."""
        self._last_flush = time.monotonic()
        if self.path is None or not (self._dirty or force):
            return
        import pyarrow as pa
        import pyarrow.parquet as pq

        rows = self.rows()
        columns = list(dict.fromkeys(k for row in rows for k in row))
        data = {c: [row.get(c) for row in rows] for c in columns}
        arrays = {}
        for c, values in data.items():
            kinds = {type(v) for v in values if v is not None}
            if kinds <= {bool}:
                arrays[c] = pa.array(values, pa.bool_())
            elif kinds == {bytes}:
                arrays[c] = pa.array(values, pa.binary())
            elif kinds <= {int, float, bool}:
                arrays[c] = pa.array([None if v is None else float(v) for v in values],
                                     pa.float64())
            else:
                arrays[c] = pa.array([None if v is None else str(v) for v in values],
                                     pa.string())
        table = pa.table(arrays) if arrays else pa.table({"kind": pa.array([], pa.string())})
        table = table.replace_schema_metadata({METADATA_KEY: json.dumps(
            self.meta, allow_nan=True).encode()})
        with atomic_path(self.path) as tmp:
            pq.write_table(table, tmp)
        self._dirty = False
