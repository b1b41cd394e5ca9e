"""The files of ``hpm feasibility --out DIR``, written whole or not at all:
``required.csv`` (what the motion asks of each leg at each controller
sample), ``feasibility.json`` (each leg's peaks against its limits, and the
first limit that binds) and ``feasibility.png`` (each quantity against its
limit)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..output.files import atomic_folder, atomic_write_json, atomic_write_text
from ..output.plots import pyplot, save_figure
from .feasibility import FRICTION_NOTE, LIMITS, Binding, Requirement, first_binding

__all__ = ["FEASIBILITY_FILES", "REQUIRED_QUANTITIES", "required_columns", "required_table",
           "feasibility_summary", "feasibility_figure", "write_feasibility"]

FEASIBILITY_FILES = ("required.csv", "feasibility.json", "feasibility.png")

# Each leg's columns of required.csv: (name pattern, Requirement attribute).
REQUIRED_QUANTITIES = (("l{i}_m", "lengths"), ("ldot{i}_m_s", "rates"), ("f{i}_N", "forces"),
                       ("q{i}_m3_s", "flows"), ("p{i}_Pa", "pressures"), ("u{i}_V", "commands"))


def required_columns(legs: int) -> list[str]:
    """``t_s``, then for each leg i from 1 its length, rate, force, flow,
    load pressure and valve command."""
    return ["t_s"] + [name.format(i=i) for i in range(1, legs + 1)
                      for name, _ in REQUIRED_QUANTITIES]


def required_table(req: Requirement) -> np.ndarray:
    """The rows of ``required.csv``: (n, 1 + 6 N)."""
    per_leg = np.stack([getattr(req, attribute) for _, attribute in REQUIRED_QUANTITIES], axis=-1)
    return np.column_stack([req.t, per_leg.reshape(len(req.t), -1)])


def _required_csv(req: Requirement) -> str:
    """Every value as Python writes a float back exactly (``repr``)."""
    lines = [",".join(required_columns(req.legs))]
    lines += [",".join(map(repr, row)) for row in required_table(req).tolist()]
    return "\n".join(lines) + "\n"


def _peak(values, t, limit=None) -> dict:
    """The least, the greatest and the largest in size with its time; with a
    limit, the peak's share of it and the margin left, ``1 - share``."""
    k = int(np.argmax(np.abs(values)))
    out = {"min": float(values.min()), "max": float(values.max()), "peak": float(values[k]),
           "t_peak_s": float(t[k])}
    if limit is not None:
        share = abs(float(values[k])) / float(limit)
        out.update(limit=float(limit), share=share, margin=1.0 - share)
    return out


def _leg_summary(req: Requirement, i: int) -> dict:
    lim, t = req.limits, req.t
    low, high = float(lim.min_lengths[i]), float(lim.max_lengths[i])
    lengths = req.lengths[:, i]
    return {"leg": i + 1,
            "length_m": {**_peak(lengths, t), "stroke": [low, high],
                         "margin_lower": float(lengths.min() - low),
                         "margin_upper": float(high - lengths.max())},
            "rate_m_s": _peak(req.rates[:, i], t),
            "force_N": _peak(req.forces[:, i], t, lim.stall_force),
            "flow_m3_s": _peak(req.flows[:, i], t, lim.flow_limit[i]),
            "pressure_Pa": _peak(req.pressures[:, i], t, lim.supply_pressure),
            "command_V": _peak(req.commands[:, i], t, lim.command_limit)}


def _binding_summary(binding: Binding | None):
    if binding is None:
        return None
    return {"t_s": binding.t_s, "sample": binding.index,
            "limits": [{"limit": key, "what": LIMITS[key], "legs": list(legs),
                        "values": list(values), "bound": bound}
                       for key, legs, values, bound in binding.items]}


def feasibility_summary(req: Requirement, binding: Binding | None) -> dict:
    """``feasibility.json``: the motion, the limits, each leg's peaks and
    margins, the singularity's worst, and the first binding limit (legs
    binding at the same instant all listed; null when every limit holds)."""
    lim = req.limits
    worst = int(np.argmin(req.nearness) if lim.singularity_below else np.argmax(req.nearness))
    return {
        "scenario": req.scenario, "trajectory": req.trajectory,
        "duration_s": float(req.t[-1]), "samples": len(req.t), "feasible": binding is None,
        "friction": FRICTION_NOTE,
        "valve": {"k1_V_per_mm_s": req.valve.k1_V_per_mm_s.tolist(),
                  "k2_V_per_N": req.valve.k2.tolist(), "command_limit_V": lim.command_limit,
                  "flow_limit_m3_s": lim.flow_limit.tolist()},
        "cylinder": {"area_m2": req.valve.area, "supply_pressure_Pa": lim.supply_pressure,
                     "stall_force_N": lim.stall_force},
        "legs": [_leg_summary(req, i) for i in range(req.legs)],
        "singularity": {"measure": lim.singularity_name, "limit": lim.singularity_limit,
                        "worst": float(req.nearness[worst]), "t_s": float(req.t[worst]),
                        "bad": "below" if lim.singularity_below else "above"},
        "first_binding": _binding_summary(binding),
    }


def _panels(req: Requirement):
    """(label, values (n, N), limits (k, N) per leg) of each panel, in the
    units it is drawn in; the singularity's for the pose, (n, 1) and (1, 1)."""
    lim, legs = req.limits, req.legs

    def both(limit):
        return np.array([-1.0, 1.0])[:, None] * np.broadcast_to(limit, legs)

    return [("length [m]", req.lengths, np.stack([lim.min_lengths, lim.max_lengths])),
            ("force [kN]", req.forces * 1e-3, both(lim.stall_force * 1e-3)),
            ("flow [l/min]", req.flows * 6e4, both(lim.flow_limit * 6e4)),
            ("load pressure [bar]", req.pressures * 1e-5, both(lim.supply_pressure * 1e-5)),
            ("valve command [V]", req.commands, both(lim.command_limit)),
            (lim.singularity_name.replace("_", " "), req.nearness[:, None],
             np.array([[lim.singularity_limit]]))]


def feasibility_figure(req: Requirement, binding: Binding | None):
    """Each leg's length, force, flow, load pressure and valve command, and
    the pose's singularity measure, against their limits (dashed, ``gid``
    ``"limit"``: black where every leg has the same, else in the leg's
    colour; each leg's line ``gid`` ``"leg i"``), the first binding instant
    marked (``gid`` ``"first binding"``). Returns the figure."""
    plt = pyplot()
    panels = _panels(req)
    fig, axes = plt.subplots(len(panels), 1, figsize=(9, 2.0 * len(panels)), sharex=True)
    for ax, (label, values, limits) in zip(axes, panels):
        shared = np.all(limits == limits[:, :1])
        for i in range(values.shape[1]):
            name = f"leg {i + 1}" if values.shape[1] == req.legs else "pose"
            (line,) = ax.plot(req.t, values[:, i], lw=1.0, label=name)
            line.set_gid(name)
            for bound in ([] if shared else limits[:, i]):
                ax.axhline(bound, color=line.get_color(), ls="--", lw=0.9).set_gid("limit")
        for bound in (limits[:, 0] if shared else []):
            ax.axhline(bound, color="k", ls="--", lw=0.9).set_gid("limit")
        if binding is not None:
            ax.axvline(binding.t_s, color="r", lw=0.9).set_gid("first binding")
        ax.set_ylabel(label, fontsize=8)
    axes[0].legend(loc="upper right", ncol=min(req.legs, 6), fontsize=7)
    axes[-1].set_xlabel("t [s]")
    verdict = ("every limit holds" if binding is None else
               f"first limit binds at t = {binding.t_s:.2f} s")
    fig.suptitle(f"trajectory {req.trajectory} on {req.scenario}: {verdict} (friction excluded)",
                 fontsize=10)
    fig.tight_layout()
    return fig


def write_feasibility(req: Requirement, out_dir) -> tuple[dict, Binding | None]:
    """Write :data:`FEASIBILITY_FILES` as folder ``out_dir`` (replacing an
    earlier one whole); returns the summary and the first binding."""
    binding = first_binding(req)
    summary = feasibility_summary(req, binding)
    fig = feasibility_figure(req, binding)
    try:
        with atomic_folder(out_dir) as tmp:
            atomic_write_text(Path(tmp) / "required.csv", _required_csv(req))
            atomic_write_json(Path(tmp) / "feasibility.json", summary)
            save_figure(fig, Path(tmp) / "feasibility.png", dpi=90)
    finally:
        pyplot().close(fig)
    return summary, binding
