"""Random sweep and targets files, near their schema and not, and random YAML
text: loading gives a checked study or one InputError naming the file (a
TrajectoryError for a waypoint file), never a traceback, and never a gibibyte.
A sweep that loads has a results schema Parquet can hold before it runs."""

import tracemalloc
from pathlib import Path

import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hpm.analysis.fit.targets import load_targets
from hpm.analysis.sweep.results import results_schema, results_table
from hpm.analysis.sweep.spec import SweepSpec, load_sweep
from hpm.plant.errors import InputError
from hpm.systems.trajectories import TrajectoryError

from test_disk_signals_concurrency import PIECES

# Numbers that hurt: huge, tiny, not finite, of 400 digits.
NUMBERS = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-3, 40),
                    st.sampled_from([5e-324, 1e300, -1e308, 10**400, 0, 1e-9]))
SCALARS = st.one_of(st.none(), st.booleans(), NUMBERS, st.text(max_size=6),
                    st.sampled_from(["a\nb", "../x", "x.yaml", "/etc/passwd"]))
KEYS = st.sampled_from(["rig.friction.coulomb_N", "rig.payload.mass_kg", "rig.sensors.seed",
                        "controller.k1_V_per_mm_s[0]", "controller.k1_V_per_mm_s",
                        "rig.valve.dead_zone_V", "name", "rig.actuator", "rig.friction",
                        "controller", "status", "rig.nope", "simulation.time_step_s"])
PARAMETER = st.one_of(SCALARS, st.fixed_dictionaries({}, optional={
    "distribution": st.sampled_from(["uniform", "normal", "choice", "grid", "beta"]),
    "low": NUMBERS, "high": NUMBERS, "mean": NUMBERS, "std": NUMBERS,
    "values": st.lists(st.one_of(NUMBERS, SCALARS, st.lists(NUMBERS, max_size=3)), max_size=4),
    "weights": st.lists(NUMBERS, max_size=4), "count": st.one_of(st.integers(-2, 30), SCALARS),
    "relative": st.one_of(st.booleans(), SCALARS), "reason": SCALARS}))
SWEEPS = st.fixed_dictionaries({}, optional={
    "name": SCALARS, "description": SCALARS,
    "scenario": st.sampled_from(["paper", "realistic", "nope", 5, "/proc/version", "x.yaml"]),
    "set": st.one_of(SCALARS, st.dictionaries(KEYS, SCALARS, max_size=2)),
    "uncertainty": st.sampled_from(["paper", "nope", 3]),
    "parameters": st.one_of(SCALARS, st.dictionaries(KEYS, PARAMETER, max_size=3)),
    "controllers": st.one_of(SCALARS, st.lists(st.sampled_from(["a", "b", "ccpm", "pid", 3]),
                                               max_size=3)),
    "trajectories": st.one_of(SCALARS, st.lists(st.sampled_from([1, 2, "2", 3, "w.yaml"]),
                                                max_size=3)),
    "duration_s": st.one_of(st.floats(0.001, 2.0), SCALARS),
    "samples": st.one_of(st.integers(-1, 4), st.sampled_from([10**6, 10**7]), SCALARS),
    "seed": st.one_of(st.integers(-1, 2**64), SCALARS)})
TERM = st.fixed_dictionaries({}, optional={
    "trajectory": st.sampled_from([1, 2, 3, "w.yaml", True]),
    "controller": st.sampled_from(["a", "d", "pid", 1]),
    "cylinder": st.one_of(st.integers(0, 4), st.lists(st.integers(0, 4), max_size=3), SCALARS)})
TARGETS = st.fixed_dictionaries({}, optional={
    "name": SCALARS, "description": SCALARS,
    "iae": st.one_of(SCALARS, st.lists(st.one_of(SCALARS, TERM.flatmap(
        lambda term: st.fixed_dictionaries({**{k: st.just(v) for k, v in term.items()},
                                            "iae_mm_s": NUMBERS}))), max_size=4)),
    "calibration": st.one_of(SCALARS, st.fixed_dictionaries({}, optional={
        "k1_V_per_mm_s": st.lists(NUMBERS, max_size=4), "k2_V_per_N": SCALARS})),
    "relations": st.one_of(SCALARS, st.lists(st.fixed_dictionaries({}, optional={
        "name": SCALARS, "numerator": TERM, "denominator": TERM, "below": NUMBERS,
        "above": NUMBERS, "about": NUMBERS, "tolerance": NUMBERS}), max_size=2))})
WAYPOINTS = ("waypoints:\n  - {t_s: 0, z_m: 0.6, alpha_rad: 0, beta_rad: 0}\n"
             "  - {t_s: 1, z_m: 0.62, alpha_rad: 0, beta_rad: 0}\n")
EXAMPLES = settings(max_examples=80, deadline=None,
                    suppress_health_check=[HealthCheck.too_slow,
                                           HealthCheck.function_scoped_fixture])


def _load(load, path):
    """``load(path)``: its result, or None after an InputError (a
    TrajectoryError) of one line naming ``path``; under a gibibyte either way."""
    tracemalloc.start()
    try:
        return load(path)
    except (InputError, TrajectoryError) as err:
        text = str(err)
        assert "\n" not in text and len(text) <= 600, text
        assert path.name in text or "--" in text, text
        return None
    finally:
        _, peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
        assert peak < 2**30


def _document(tmp_path, name: str, document) -> "Path":
    (tmp_path / "w.yaml").write_text(WAYPOINTS)
    path = tmp_path / name
    path.write_text(yaml.safe_dump(document))
    return path


@EXAMPLES
@given(document=SWEEPS)
def test_random_sweep_files(tmp_path, document):
    spec = _load(load_sweep, _document(tmp_path, "s.yaml", document))
    if spec is None:
        return
    assert isinstance(spec, SweepSpec) and spec.run_count >= 1
    schema = results_schema(spec)  # every column's type, from the file alone
    assert len(set(schema.names)) == len(schema.names)
    if spec.run_count <= 50:
        runs = spec.runs()
        rows = [{"run": r.index, "sample": r.sample, "grid": r.grid,
                 "controller": r.controller, "trajectory": r.trajectory, **r.values,
                 "status": "invalid", "message": ""} for r in runs]
        assert results_table(rows, spec, len(runs)).schema.equals(schema)


@EXAMPLES
@given(document=TARGETS)
def test_random_targets_files(tmp_path, document):
    targets = _load(load_targets, _document(tmp_path, "t.yaml", document))
    if targets is not None:
        assert targets.values or targets.relations


@EXAMPLES
@given(pieces=st.lists(PIECES, max_size=60), repeat=st.integers(1, 3))
def test_random_yaml_text_as_a_sweep_or_targets(tmp_path, pieces, repeat):
    path = tmp_path / "random.yaml"
    path.write_text("".join(pieces) * repeat)
    _load(load_sweep, path)
    _load(load_targets, path)
