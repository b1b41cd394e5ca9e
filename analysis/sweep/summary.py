"""A sweep's summary: the distributions of IAE and contour IAE per controller
and trajectory, each metric's rank correlation with each parameter (a
tornado chart), and an HTML page beside the results table."""

from __future__ import annotations

import html
import math
from pathlib import Path

import numpy as np

from hpm.diagrams.registry import controller_entry

from ..output.files import atomic_write_json, atomic_write_text
from ..output.plots import pyplot, save_figure
from .results import ID_COLUMNS, STATUSES, TIMING_COLUMNS

__all__ = ["HEADLINE", "headline", "groups", "quantiles", "sensitivity", "plot_distributions",
           "plot_sensitivity", "write_summary"]


def headline(legs: int = 3) -> tuple[str, ...]:
    """The metrics summarised: each leg's IAE, then the contour IAE."""
    return tuple(f"iae_mm_s_{i}" for i in range(1, legs + 1)) + ("contour_iae_mm_s",)


# The paper rig's three cylinders.
HEADLINE = headline()


def _title(metric: str) -> str:
    if metric == "contour_iae_mm_s":
        return "contour IAE [mm s]"
    return f"IAE, cylinder {metric.rsplit('_', 1)[1]} [mm s]"


def _ok_rows(table) -> list[dict]:
    return [row for row in table.to_pylist() if row["status"] == "ok"]


def groups(table) -> dict:
    """``{(controller, trajectory): [rows that ran]}`` in the table's order."""
    out = {}
    for row in _ok_rows(table):
        out.setdefault((row["controller"], row["trajectory"]), []).append(row)
    return out


def quantiles(values) -> dict:
    """min, 5 %, median, 95 %, max and mean of ``values``."""
    v = np.asarray(values, float)
    q = np.quantile(v, [0.0, 0.05, 0.5, 0.95, 1.0])
    return {"n": int(v.size), "min": q[0], "p05": q[1], "median": q[2], "p95": q[3], "max": q[4],
            "mean": float(v.mean())}


def _numeric_parameters(spec, rows) -> list[str]:
    keys = []
    for p in spec.parameters:
        values = [row[p.key] for row in rows]
        if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values):
            keys.append(p.key)
    return keys


def _metric_columns(table) -> list[str]:
    skip = set(ID_COLUMNS) | set(TIMING_COLUMNS) | {"status", "message"}
    return [c for c in table.column_names if c not in skip
            and table.schema.field(c).type.__str__() in ("double", "float", "int64")]


def sensitivity(table, spec) -> dict:
    """Spearman rank correlation of each metric with each numeric parameter,
    per ``(controller, trajectory)``: ``{group: {metric: {parameter: rho}}}``.
    ``nan`` where either side does not vary."""
    from scipy.stats import spearmanr

    params = [p.key for p in spec.parameters if p.key in table.column_names]
    metrics = [c for c in _metric_columns(table) if c not in params]
    out = {}
    for group, rows in groups(table).items():
        keys = [k for k in _numeric_parameters(spec, rows) if k in params]
        result = {}
        for metric in metrics:
            y = np.array([row[metric] for row in rows], float)
            result[metric] = {}
            for key in keys:
                x = np.array([row[key] for row in rows], float)
                if len(rows) < 3 or np.ptp(x) == 0 or np.ptp(y) == 0 or not np.all(np.isfinite(y)):
                    rho = math.nan
                else:
                    rho = float(spearmanr(x, y).statistic)
                result[metric][key] = rho
        out[group] = result
    return out


def _label(controller: str) -> str:
    return controller_entry(controller).label


def plot_distributions(table, path, title: str, legs: int = 3) -> Path:
    """Box plots of each of the ``legs`` cylinders' IAE and the contour IAE,
    one box per controller, one column per trajectory."""
    plt = pyplot()
    by_group = groups(table)
    controllers = list(dict.fromkeys(c for c, _ in by_group))
    trajectories = list(dict.fromkeys(t for _, t in by_group))
    metrics = headline(legs)
    fig, axes = plt.subplots(len(metrics), max(1, len(trajectories)), squeeze=False,
                             figsize=(3.0 * max(1, len(trajectories)) + 0.6, 1.7 * len(metrics)),
                             sharex=True)
    for j, trajectory in enumerate(trajectories):
        axes[0, j].set_title(f"trajectory {trajectory}", fontsize=9)
        for i, metric in enumerate(metrics):
            ax = axes[i, j]
            data = [[row[metric] for row in by_group.get((c, trajectory), [])]
                    for c in controllers]
            positions = [k for k, d in enumerate(data) if d]
            if positions:
                parts = ax.boxplot([data[k] for k in positions], positions=positions,
                                   widths=0.6, patch_artist=True, showfliers=True,
                                   flierprops={"markersize": 2})
                for box, k in zip(parts["boxes"], positions):
                    box.set_facecolor(controller_entry(controllers[k]).colour)
                    box.set_alpha(0.7)
                values = [v for k in positions for v in data[k]]
                if min(values) > 0 and max(values) / min(values) > 30:
                    from matplotlib.ticker import NullFormatter

                    ax.set_yscale("log")
                    ax.yaxis.set_minor_formatter(NullFormatter())
            ax.tick_params(labelsize=7)
            if j == 0:
                ax.set_ylabel(_title(metric), fontsize=7)
    for ax in axes[-1]:
        ax.set_xticks(range(len(controllers)))
        ax.set_xticklabels([c.replace("_", "\n+") for c in controllers], fontsize=7)
    fig.suptitle(title, fontsize=9)
    fig.tight_layout(rect=(0, 0, 1, 1 - 0.3 / fig.get_figheight()))
    out = save_figure(fig, path, dpi=80)
    plt.close(fig)
    return out


def plot_sensitivity(rho: dict, path, title: str, legs: int = 3) -> Path:
    """Tornado charts: per group, each parameter's rank correlation with the
    IAE of each of the ``legs`` cylinders and the contour IAE, largest first."""
    plt = pyplot()
    metrics = headline(legs)
    items = list(rho.items())
    cols = min(2, max(1, len(items)))
    rows = max(1, math.ceil(len(items) / cols))
    params = sorted({k for _, r in items for m in metrics for k in r.get(m, {})})
    # a bar per metric in each parameter's row
    bar = 0.8 / len(metrics)
    height = max(1.6, 0.08 * len(metrics) * len(params) + 0.8)
    fig, axes = plt.subplots(rows, cols, squeeze=False, figsize=(4.6 * cols, height * rows))
    colours = [f"C{i}" for i in range(legs)] + ["black"]
    for ax, ((controller, trajectory), result) in zip(axes.flat, items):
        strength = {k: max((abs(result.get(m, {}).get(k, math.nan)) for m in metrics
                            if not math.isnan(result.get(m, {}).get(k, math.nan))), default=0.0)
                    for k in params}
        order = sorted(params, key=lambda k: strength[k])
        y = np.arange(len(order))
        for n, metric in enumerate(metrics):
            values = [result.get(metric, {}).get(k, math.nan) for k in order]
            ax.barh(y + (n - (len(metrics) - 1) / 2) * bar, np.nan_to_num(values), height=bar,
                    color=colours[n], label=_title(metric).split(" [")[0])
        ax.set_yticks(y)
        ax.set_yticklabels(order, fontsize=6)
        ax.set_xlim(-1, 1)
        ax.axvline(0, color="0.5", lw=0.6)
        ax.tick_params(axis="x", labelsize=7)
        ax.set_title(f"{_label(controller)}, trajectory {trajectory}", fontsize=8)
        ax.set_xlabel("Spearman rank correlation", fontsize=7)
    for ax in list(axes.flat)[len(items):]:
        ax.axis("off")
    if items:
        axes.flat[0].legend(fontsize=6, loc="lower right")
    fig.suptitle(title, fontsize=9)
    fig.tight_layout(rect=(0, 0, 1, 1 - 0.3 / fig.get_figheight()))
    out = save_figure(fig, path, dpi=80)
    plt.close(fig)
    return out


def _describe(p) -> str:
    if p.distribution == "uniform":
        text = f"uniform [{p.low:g}, {p.high:g}]"
    elif p.distribution == "normal":
        text = f"normal mean {p.mean:g}, std {p.std:g}, within [{p.low:g}, {p.high:g}]"
    else:
        text = f"{p.distribution} of {list(p.values)}"
    return text + (" (fraction of the base value)" if p.relative else "")


def _fmt(x) -> str:
    return "" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.3g}"


def write_summary(table, spec, out) -> dict:
    """``summary.html``, ``summary.json``, ``distributions.png`` and
    ``sensitivity.png`` in ``out``; returns what summary.json holds (null
    where a correlation is undefined)."""
    out = Path(out)
    title = f"sweep '{spec.name}' on '{spec.scenario_name}', {spec.duration_s:g} s per run"
    counts = {s: 0 for s in STATUSES}
    for status in table.column("status").to_pylist():
        counts[status] = counts.get(status, 0) + 1
    stats = {f"{c} / {t}": {m: quantiles([row[m] for row in rows]) for m in headline(spec.legs)
                            if m in table.column_names}
             for (c, t), rows in groups(table).items()}
    rho = sensitivity(table, spec)
    plot_distributions(table, out / "distributions.png", title, spec.legs)
    plot_sensitivity(rho, out / "sensitivity.png", f"{title}: sensitivity", spec.legs)
    summary = {
        "name": spec.name, "scenario": spec.scenario_name, "duration_s": spec.duration_s,
        "samples": spec.samples, "seed": spec.seed, "runs": table.num_rows, "status": counts,
        "quantiles": stats,
        "sensitivity": {f"{c} / {t}": r for (c, t), r in rho.items()},
    }
    atomic_write_json(out / "summary.json", summary, indent=1)
    atomic_write_text(out / "summary.html", _summary_html(table, spec, title, counts, stats, rho))
    return summary


def _summary_html(table, spec, title: str, counts: dict, stats: dict, rho: dict) -> str:
    esc = html.escape
    parts = [f"<!doctype html><html><head><meta charset='utf-8'><title>{esc(title)}</title>",
             "<style>body{font-family:sans-serif;max-width:70em;margin:1em auto}"
             "table{border-collapse:collapse;font-size:0.85em}td,th{border:1px solid #ccc;"
             "padding:2px 6px;text-align:right}th{background:#eee}img{max-width:100%}</style>"
             "</head><body>", f"<h1>{esc(title)}</h1>"]
    if spec.description:
        parts.append(f"<p>{esc(spec.description)}</p>")
    parts.append(f"<p>{table.num_rows} runs ({spec.samples} samples, seed {spec.seed}): "
                 + ", ".join(f"{n} {esc(s)}" for s, n in counts.items()) + ". Rows in "
                 "<code>results.parquet</code>.</p>")
    parts.append("<h2>Parameters</h2><table><tr><th>key</th><th>base</th><th>distribution"
                 "</th><th>reason</th></tr>")
    for p in spec.parameters:
        parts.append(f"<tr><td>{esc(p.key)}</td><td>{esc(repr(p.base))}</td>"
                     f"<td>{esc(_describe(p))}</td><td style='text-align:left'>"
                     f"{esc(p.reason)}</td></tr>")
    columns = ("n", "min", "p05", "median", "p95", "max", "mean")
    parts.append("</table><h2>Distributions</h2><img src='distributions.png' alt='IAE "
                 "distributions'><table><tr><th>controller / trajectory</th><th>metric</th>"
                 + "".join(f"<th>{k}</th>" for k in columns) + "</tr>")
    for group, metrics in stats.items():
        for metric, q in metrics.items():
            parts.append(f"<tr><td>{esc(group)}</td><td>{esc(metric)}</td>"
                         + "".join(f"<td>{_fmt(q[k])}</td>" for k in columns) + "</tr>")
    parts.append("</table><h2>Sensitivity (Spearman rank correlation)</h2>"
                 "<img src='sensitivity.png' alt='tornado charts'>")
    for (c, t), result in rho.items():
        keys = sorted({k for r in result.values() for k in r})
        parts.append(f"<h3>{esc(_label(c))}, trajectory {esc(t)}</h3><table><tr><th>metric"
                     "</th>" + "".join(f"<th>{esc(k)}</th>" for k in keys) + "</tr>")
        for metric, r in result.items():
            parts.append(f"<tr><td>{esc(metric)}</td>"
                         + "".join(f"<td>{_fmt(r.get(k))}</td>" for k in keys) + "</tr>")
        parts.append("</table>")
    parts += _failed_rows_html(table)
    parts.append("</body></html>")
    return "\n".join(parts)


def _failed_rows_html(table) -> list[str]:
    failed = [row for row in table.to_pylist() if row["status"] != "ok"]
    if not failed:
        return []
    esc = html.escape
    parts = [f"<h2>Runs that failed ({len(failed)})</h2><table><tr><th>run</th>"
             "<th>status</th><th>message</th></tr>"]
    for row in failed[:50]:
        parts.append(f"<tr><td>{row['run']}</td><td>{esc(row['status'])}</td>"
                     f"<td style='text-align:left'>{esc(row['message'])}</td></tr>")
    return parts + ["</table>"]
