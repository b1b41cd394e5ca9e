# ---
# jupyter:
#   jupytext:
#     formats: ipynb,py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # A tour of hpm
#
# The hydraulic parallel manipulator of *Force computation and continuous path tracking for
# hydraulic parallel manipulators* (Control Engineering Practice, 2008) on Drake: build a
# controller variant, draw it, simulate it, plot it, compare two controllers, watch it move
# and run a small sweep. Every number below is computed here.

# %%

import matplotlib.pyplot as plt
import numpy as np
from IPython.display import HTML, SVG, display

from hpm.analysis.run import contour_iae_mm_s, iae_mm_s, run_metrics, simulate
from hpm.diagrams import build_controller, controller_entry, controllers
from hpm.plant import load_scenario, with_changes
from hpm.systems import PaperTrajectory

scenario = load_scenario("paper")
print("controllers:", controllers())

# %% [markdown]
# ## Build a variant and draw it
# `build_controller` adds the paper's Fig. 9 blocks by name; the drawing is made from that
# `Diagram`'s own connections.

# %%
from hpm.analysis.output import figure_dot, render_graphviz

loop = build_controller("ccpm_force", PaperTrajectory(2), scenario, duration=4.0)
print(sorted(loop.blocks))
svg = render_graphviz(figure_dot(loop.diagram), "tour_ccpm_force.svg")
display(SVG(filename=str(svg)))

# %% [markdown]
# ## Drake's own Simulator
# The Diagram's default context is the loop's initial state (the rig at rest on the path's
# first pose, the sensors holding its reading, the first command held), so Drake's
# `Simulator` runs it as it is; `loop.signals` names what its logger recorded. This is the
# path `simulate()` takes, and gives its log to the bit.

# %%
from pydrake.systems.analysis import Simulator

simulator = Simulator(loop.diagram)
simulator.AdvanceTo(1.0)
signals = loop.signals(simulator.get_context())
print("samples:", signals.time_s.size, " last lengths [m]:", np.round(signals.lengths_m[-1], 4),
      " last valve commands [V]:", np.round(signals.valve_command_V[-1], 3))

# %% [markdown]
# ## Simulate and plot
# Trajectory 2 (the fast one) for 4 s, velocity control with computed force (b).

# %%
log = simulate("velocity_force", 2, scenario, 4.0)
print("IAE per cylinder [mm s]:", np.round(iae_mm_s(log), 2))
fig, ax = plt.subplots(figsize=(8, 3))
for i in range(3):
    ax.plot(log.t, (log.column(f"l{i + 1}_ref_m") - log.column(f"l{i + 1}_m")) * 1e3,
            label=f"cylinder {i + 1}")
ax.set_xlabel("t [s]")
ax.set_ylabel("l_ref - l [mm]")
ax.legend(loc="upper right")
plt.show()

# %% [markdown]
# ## Compare two controllers
# Velocity control (a) against velocity control with computed force (b), same path.

# %%
runs = {name: simulate(name, 2, scenario, 4.0) for name in ("velocity", "velocity_force")}
fig, ax = plt.subplots(figsize=(8, 3))
for name, run in runs.items():
    entry = controller_entry(name)
    ax.plot(run.t, (run.column("l1_ref_m") - run.column("l1_m")) * 1e3, color=entry.colour,
            label=f"{entry.label}: IAE {iae_mm_s(run)[0]:.1f} mm s")
ax.set_xlabel("t [s]")
ax.set_ylabel("cylinder 1 error [mm]")
ax.legend(loc="upper right")
plt.show()
for name, run in runs.items():
    m = run_metrics(run)
    print(f"{name:15s} IAE {np.round(m['iae_mm_s'], 2)}  contour IAE "
          f"{contour_iae_mm_s(run):.2f} mm s  saturated {np.round(m['saturated_share'], 3)}")

# %% [markdown]
# ## Watch it move
# A Meshcat recording of the run, replayed inline (drag to rotate).

# %%
from hpm.analysis.run import animate

path, _ = animate("ccpm_force", "2", scenario, "tour_animation.html", 2.0)
page = path.read_text()
display(HTML(f'<iframe srcdoc="{page.replace(chr(34), "&quot;")}" width="100%" '
             'height="420" style="border:0"></iframe>'))

# %% [markdown]
# ## A small sweep
# The paper rig's uncertainty set (payload, calibration errors, friction, dead zone, bulk
# modulus), 3 samples of 1 s on two worker processes: one Parquet-ready row per run.

# %%
from hpm.analysis.execution import ProcessExecutor
from hpm.analysis.sweep import load_sweep, sweep

spec = load_sweep("monte_carlo").with_options(samples=3, duration_s=1.0)
with ProcessExecutor(2) as executor:
    table = sweep(spec, executor=executor, summary=False)
print(f"sweep rows: {table.num_rows}, statuses: {sorted(set(table.column('status').to_pylist()))}")
print("IAE cylinder 1 [mm s]:", np.round(table.column("iae_mm_s_1").to_pylist(), 2)
      if "iae_mm_s_1" in table.column_names else table.column_names[:12])

# %% [markdown]
# ## Your own rig
# Scenarios are frozen values: change one with `with_changes`, which takes the dotted keys
# of `--set` and checks them as a scenario file is (a value out of range is refused, naming
# the field and the range). Here the payload is 20 % heavier than the controller's model
# assumes.

# %%
heavier = with_changes(scenario, {"rig.payload.mass_kg": 1.2 * scenario.rig.payload.mass_kg})
print(heavier.changes)
try:
    with_changes(scenario, {"rig.cylinder.bore_m": 25.0})  # metres meant as millimetres
except ValueError as err:
    print(err)
for rig, name in ((scenario, "paper"), (heavier, "payload +20 %")):
    print(f"{name:14s} IAE (b) {np.round(iae_mm_s(simulate('b', 2, rig, 4.0)), 2)}")
