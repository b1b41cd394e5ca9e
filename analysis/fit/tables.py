"""The report's tables, from ``evaluations.parquet`` alone: what was
measured (the store's metadata) against what the rigs gave (its rows).

:func:`store_tables` gives every table the report shows and ``fit.json``
holds: the targets at the start and the optimum (on the rig's readings and
on the true stroke), the duration-free ratios, the ensemble's predictions
with their intervals, the valve saturation and end-stop contact of the
fitted rigs on every target run, and what the search reached.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import FitError
from .ensemble import effective_size, measurement_sd, summarise
from .store import COMPLETE, read_store

__all__ = ["store_tables", "reach_rows", "REACH_BAND"]

# The band a value counts as reproduced within (the fit on all twelve values asks +-20 %).
REACH_BAND = 0.2
_SEARCH = ("cma", "polish")


def _num(v) -> float:
    return math.nan if v is None else float(v)


def _clean(x):
    return None if isinstance(x, float) and not math.isfinite(x) else x


def _params(row: dict) -> dict:
    return {k: v for k, v in row.items() if k.startswith("p:") and v is not None}


def store_tables(path) -> dict:
    """Every table of a whole fit's report from its ``evaluations.parquet``.

    Raises FitError for a store whose fit did not end (``state`` not
    ``complete``): its tables would look whole and not be."""
    rows, meta = read_store(path)
    if meta.get("state") != COMPLETE:
        raise FitError(f"{path}: the fit that wrote it did not end (state "
                       f"{meta.get('state')!r}); resume it (--resume) before reading its tables")
    evaluations = {r["key"]: r for r in rows if r["kind"] == "evaluation"}
    runs = [r for r in rows if r["kind"] == "run"]
    optimum, start = evaluations.get("optimum"), evaluations.get("start")
    ensemble = [evaluations[k] for k in sorted(evaluations) if k.startswith("ensemble:")]
    error_sd = float(meta.get("ensemble_sd", meta["error_sd"]))
    tables = {"targets_table": _targets(meta, optimum, start),
              "ratios_table": _ratios(meta, optimum),
              "saturation_table": _saturation(meta, optimum, ensemble, runs),
              "reach": _reach(meta, [evaluations[k] for k in sorted(evaluations)
                                     if k.startswith("search:")])}
    if ensemble:
        weights = np.array([_num(r.get("weight")) for r in ensemble])
        tables["ensemble"] = {"size": len(ensemble), "effective_size": effective_size(weights),
                              "error_sd": error_sd, "measurement_sd": float(meta["error_sd"]),
                              "model_sd": float(meta.get("model_sd", 0.0)),
                              "sample_scale": float(meta.get("sample_scale", 1.0)),
                              "seed": int(meta["seed"])}
        tables["predictions_table"] = _predictions(meta, ensemble, weights, error_sd)
        tables["ensemble_parameters"] = [
            {"key": p["key"], "low_bound": p["low"], "high_bound": p["high"],
             **summarise(np.array([_num(r.get(f"p:{p['key']}")) for r in ensemble]), weights,
                         0.0)} for p in meta["parameters"]]
    return _json_clean(tables)


def _json_clean(x):
    if isinstance(x, dict):
        return {k: _json_clean(v) for k, v in x.items()}
    if isinstance(x, list):
        return [_json_clean(v) for v in x]
    if isinstance(x, (np.floating, float)):
        return _clean(float(x))
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, np.bool_):
        return bool(x)
    return x


def _targets(meta: dict, optimum, start) -> list[dict]:
    out = []
    for t in meta["targets"]:
        key = f"value:{t['label']}"
        model = _num((optimum or {}).get(key))
        first = _num((start or {}).get(key))
        residual = math.log(model / t["measured"]) if math.isfinite(model) and model > 0 \
            else None
        true = _num((optimum or {}).get(f"true:{t['label']}")) if t["kind"] == "iae" \
            else math.nan
        out.append({"label": t["label"], "kind": t["kind"], "controller": t["controller"],
                    "trajectory": t["trajectory"], "cylinder": t["cylinder"],
                    "unit": t["unit"], "metric": t["metric"], "measured": t["measured"],
                    "start": first, "model": model, "model_true_stroke": true,
                    "log_residual": residual,
                    "error": None if residual is None else model / t["measured"] - 1.0,
                    "fitted": t["fitted"]})
    return out


def _ratios(meta: dict, optimum) -> list[dict]:
    out = []
    for r in meta["ratios"]:
        model = _num((optimum or {}).get(f"ratio:{r['label']}"))
        out.append({"label": r["label"], "measured": r["measured"], "model": model,
                    "error": model / r["measured"] - 1.0 if math.isfinite(model) else None,
                    "fitted": r["fitted"]})
    return out


def _predictions(meta: dict, ensemble: list, weights, error_sd: float) -> list[dict]:
    """Each target and ratio over the ensemble: the member nearest the
    weighted median, the rigs' 90 % interval and the predictive one (with
    the measurement error); whether the measured value lies inside the
    predictive one (a ratio's with the error of both its values), and its
    width (high / low)."""
    out = []
    items = [("value:" + t["label"], t["label"], t["measured"], t["fitted"], t["kind"])
             for t in meta["targets"]]
    items += [("ratio:" + r["label"], r["label"], r["measured"], r["fitted"], "ratio")
              for r in meta["ratios"]]
    for column, label, measured, fitted, kind in items:
        values = np.array([_num(r.get(column)) for r in ensemble])
        s = summarise(values, weights, measurement_sd(column, error_sd,
                                                      meta.get("column_sd")))
        low, high = s["predictive_low"], s["predictive_high"]
        inside = bool(low <= measured <= high) if math.isfinite(low) else None
        out.append({"label": label, "kind": kind, "measured": measured, "fitted": fitted,
                    "member": s["member"], "value": s["value"], "median": s["median"],
                    "low": s["low"], "high": s["high"], "predictive_low": low,
                    "predictive_high": high, "inside": inside,
                    "width": high / low if low and math.isfinite(low) and low > 0 else None})
    return out


def _saturation(meta: dict, optimum, ensemble: list, runs: list) -> list[dict]:
    """Per target run and cylinder: the optimum's share of samples with the
    valve command clipped and whether it touched an end stop, and over the
    ensemble the weighted mean share and the weight of members that touched."""
    by_rig: dict = {}
    for r in runs:
        if r["status"] == "ok":
            key = tuple(sorted(_params(r).items()))
            by_rig[(key, r["controller"], r["trajectory"])] = r
    weights = [_num(e.get("weight")) for e in ensemble]
    out = []
    for controller, trajectory in meta["runs"]:
        for i in (1, 2, 3):
            entry = {"controller": controller, "trajectory": trajectory, "cylinder": i,
                     "saturated_share": None, "end_stop_contact": None,
                     "ensemble_saturated_share": None, "ensemble_end_stop_weight": None}
            if optimum is not None:
                r = by_rig.get((tuple(sorted(_params(optimum).items())), controller,
                                trajectory))
                if r is not None:
                    entry["saturated_share"] = r[f"saturated_share_{i}"]
                    entry["end_stop_contact"] = r[f"end_stop_contact_{i}"]
            shares, touched, w = [], [], []
            for e, weight in zip(ensemble, weights):
                r = by_rig.get((tuple(sorted(_params(e).items())), controller, trajectory))
                if r is not None and weight > 0:
                    shares.append(r[f"saturated_share_{i}"])
                    touched.append(float(bool(r[f"end_stop_contact_{i}"])))
                    w.append(weight)
            if w:
                entry["ensemble_saturated_share"] = float(np.average(shares, weights=w))
                entry["ensemble_end_stop_weight"] = float(np.average(touched, weights=w))
            out.append(entry)
    return out


def _reach(meta: dict, search: list, band: float = REACH_BAND) -> list[dict]:
    """For each fitted IAE value, what the search's candidates made of it:
    the range of their errors, how many put it within ``band``, the least
    objective among those and how many other fitted values were within
    ``band`` there."""
    search = [r for r in search if r.get("phase") in _SEARCH]
    targets = [t for t in meta["targets"] if t["fitted"] and t["kind"] == "iae"]
    errors = np.array([[_num(r.get(f"value:{t['label']}")) / t["measured"] - 1.0
                        for t in targets] for r in search], float).reshape(len(search),
                                                                           len(targets))
    objectives = np.array([_num(r["objective"]) for r in search])
    return reach_rows([t["label"] for t in targets], errors, objectives, band)


def reach_rows(labels, errors, objectives, band: float = REACH_BAND) -> list[dict]:
    """The reach of each value (column of ``errors``, ``model / measured -
    1`` per candidate, nan where its run failed) over candidates of
    ``objectives``."""
    errors = np.asarray(errors, float).reshape(len(objectives), len(labels))
    objectives = np.asarray(objectives, float)
    inside = np.abs(errors) <= band  # nan (a failed run) is never inside
    out = []
    for j, label in enumerate(labels):
        column = errors[:, j]
        finite = np.isfinite(column)
        within = np.flatnonzero(inside[:, j])
        entry = {"label": label, "band": band, "searched": int(finite.sum()),
                 "min_error": float(column[finite].min()) if finite.any() else None,
                 "max_error": float(column[finite].max()) if finite.any() else None,
                 "within": int(within.size), "best_objective_within": None,
                 "others_within_there": None}
        if within.size:
            k = within[np.argmin(objectives[within])]
            entry["best_objective_within"] = float(objectives[k])
            entry["others_within_there"] = int(inside[k].sum() - 1)
        out.append(entry)
    return out
