"""A sweep's results table: its columns, its Parquet files and how two
tables compare.

One row per run: the run's identity (:data:`ID_COLUMNS`), the sampled
parameters (columns named by their dotted keys), ``status`` (one of
:data:`STATUSES`) and ``message``, every metric of metrics.json (lists as
``name_1``, ``name_2``, ...), and the timing columns (:data:`TIMING_COLUMNS`),
which two runs of the same sweep never share.
"""

from __future__ import annotations

from pathlib import Path

from ..errors import ResultsError
from ..output.files import atomic_path

__all__ = ["STATUSES", "TIMING_COLUMNS", "ID_COLUMNS", "STATUS_COLUMNS", "RESULTS", "PARTIAL",
           "metric_columns", "result_columns", "results_schema", "results_table",
           "write_results", "read_table", "read_results", "results_equal", "resumed_rows"]

STATUSES = ("ok", "invalid", "guard", "error")
TIMING_COLUMNS = ("wall_time_s", "worker_peak_rss_MiB")
ID_COLUMNS = ("run", "sample", "grid", "controller", "trajectory")
STATUS_COLUMNS = ("status", "message")
# The plant model the run went on (simulation.plant); empty for a run that did not end.
PLANT_COLUMN = "plant_model"
# The Arrow type of each kind of value a column holds.
_ARROW = {"double": "float64", "int64": "int64", "string": "string", "bool": "bool_"}
RESULTS = "results.parquet"
PARTIAL = "results.partial.parquet"


def metric_columns(legs: int = 3) -> list[tuple[str, str]]:
    """``(column, kind)`` of every metric of a run on a rig of ``legs`` legs
    (one per leg as ``name_1``, ``name_2``, ...), from
    :data:`hpm.analysis.run.metrics.METRIC_FIELDS`."""
    from ..run.metrics import METRIC_FIELDS, PER_LEG

    columns = []
    for name, (count, kind) in METRIC_FIELDS.items():
        kind = "bool" if kind is bool else "double"
        columns += [(name, kind)] if count != PER_LEG else [(f"{name}_{j}", kind)
                                                             for j in range(1, legs + 1)]
    return columns


def result_columns(legs: int = 3) -> tuple[str, ...]:
    """Every column a results table has besides the sweep's parameters: a
    parameter must not be named as one of them."""
    return (ID_COLUMNS + STATUS_COLUMNS + (PLANT_COLUMN,)
            + tuple(c for c, _ in metric_columns(legs))
            + TIMING_COLUMNS)


def _arrow_type(kind: str):
    import pyarrow as pa

    if kind.startswith("list<"):
        return pa.list_(_arrow_type(kind[5:-1]))
    return getattr(pa, _ARROW[kind])()


def results_schema(spec):
    """The table's columns and their types, known from the sweep alone
    (each parameter's kind is fixed when its file is read), so that every
    row, whatever failed, fits the one schema Parquet stores."""
    import pyarrow as pa

    kinds = [("run", "int64"), ("sample", "int64"), ("grid", "int64"),
             ("controller", "string"), ("trajectory", "string")]
    kinds += [(p.key, p.kind) for p in spec.parameters]
    kinds += [(c, "string") for c in STATUS_COLUMNS + (PLANT_COLUMN,)]
    kinds += metric_columns(spec.legs)
    kinds += [(c, "double") for c in TIMING_COLUMNS]
    return pa.schema([(name, _arrow_type(kind)) for name, kind in kinds])


def results_table(rows: list[dict], spec, runs_total: int):
    import pyarrow as pa

    rows = sorted(rows, key=lambda r: r["run"])
    table = pa.Table.from_pylist(rows, schema=results_schema(spec))
    return table.replace_schema_metadata({
        "hpm.sweep.name": spec.name,
        "hpm.sweep.digest": spec.digest(),
        "hpm.sweep.runs_total": str(runs_total),
        "hpm.sweep.runs_done": str(len(rows)),
    })


def write_results(table, path: Path) -> None:
    """``table`` as Parquet at ``path``, whole or absent."""
    import pyarrow.parquet as pq

    with atomic_path(path) as tmp:
        pq.write_table(table, tmp)


def read_table(path):
    """A results table as pyarrow holds it (``results.parquet`` or
    ``results.partial.parquet``)."""
    import pyarrow.parquet as pq

    return pq.read_table(path)


def read_results(folder_or_file):
    """A sweep's results as a :class:`pandas.DataFrame`, one row per run with
    the columns of this module's docstring: a sweep's folder (its
    ``results.parquet``) or a results file."""
    path = Path(folder_or_file)
    return read_table(path / RESULTS if path.is_dir() else path).to_pandas()


def results_equal(a, b, *, ignore=TIMING_COLUMNS) -> bool:
    """Whether two results tables hold the same rows, bit for bit, timing aside."""
    drop_a = [c for c in ignore if c in a.column_names]
    drop_b = [c for c in ignore if c in b.column_names]
    return a.drop_columns(drop_a).equals(b.drop_columns(drop_b))


def resumed_rows(out: Path, spec, runs) -> list[dict]:
    for name in (RESULTS, PARTIAL):
        path = out / name
        if path.exists():
            break
    else:
        return []
    try:
        table = read_table(path)
    except Exception as err:  # pyarrow raises several kinds for a damaged file
        raise ResultsError(f"{path}: cannot be read to resume ({err}); remove it or run "
                           "without --resume") from None
    meta = {k.decode(): v.decode() for k, v in (table.schema.metadata or {}).items()}
    if meta.get("hpm.sweep.digest") != spec.digest():
        raise ResultsError(f"{path}: made by another sweep (its scenario, parameters, "
                           "controllers, trajectories, duration or seed differ); use another "
                           "--out or run without --resume")
    keep = {run.index for run in runs}
    return [row for row in table.to_pylist() if row["run"] in keep]
