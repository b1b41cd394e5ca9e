import dataclasses as dc

import numpy as np

from hpm.analysis.run.calibration import fit_constants, run_calibration
from hpm.plant.parameters import Scenario


def test_fit_recovers_exact_linear_law():
    rng = np.random.default_rng(0)
    v, f = rng.normal(size=(12, 3)), rng.normal(size=(12, 3)) * 100
    k1, k2 = np.array([20.6, 19.1, 20.2]), np.array([0.047, 0.0314, 0.0314])
    got1, got2 = fit_constants(k1 * v + k2 * f, v, f)
    np.testing.assert_allclose(got1, k1, rtol=1e-12)
    np.testing.assert_allclose(got2, k2, rtol=1e-12)


def test_calibration_recovers_the_rigs_true_constants():
    """The rig's valves differ from what the controller believes (the paper's
    values); the experiment must find the rig's own, within 2 %."""
    base = Scenario(name="paper")
    true_k1 = (np.array(base.rig.valve.k1_V_per_mm_s) * [1.06, 0.95, 1.03]).tolist()
    true_k2 = (np.array(base.rig.valve.k2_V_per_N) * [0.94, 1.05, 1.02]).tolist()
    rig = dc.replace(base.rig, valve=dc.replace(base.rig.valve, k1_V_per_mm_s=true_k1,
                                                 k2_V_per_N=true_k2))
    result = run_calibration(dc.replace(base, rig=rig))
    e1, e2 = result.relative_errors()
    np.testing.assert_allclose(result.true_k1_V_per_mm_s, true_k1)
    assert np.max(np.abs(e1)) < 0.02 and np.max(np.abs(e2)) < 0.02
    # The loads really varied: with and without payload.
    assert np.ptp(result.forces_N[:, 0]) > 50.0


def test_a_large_deviation_is_explained_by_what_the_rig_has():
    """Deviations above 10 % get a note naming the rig's departures from the
    steady law; an exact rig's fit gets none."""
    from hpm.analysis.run.calibration import CalibrationResult, deviation_notes

    base = Scenario(name="paper")
    k1, k2 = np.array(base.rig.valve.k1_V_per_mm_s), np.array(base.rig.valve.k2_V_per_N)
    off = CalibrationResult(k1 * [2.7, 1.0, 1.0], k2, k1, k2, *(np.zeros((1, 3)),) * 3)
    exact = CalibrationResult(k1 * 1.01, k2, k1, k2, *(np.zeros((1, 3)),) * 3)
    assert deviation_notes(exact, base) == []
    rough = dc.replace(base, rig=dc.replace(base.rig, valve=dc.replace(base.rig.valve,
                                                                        dead_zone_V=0.15),
                                            friction=dc.replace(base.rig.friction,
                                                                coulomb_N=15.0)))
    (note,) = deviation_notes(off, rough)
    assert "170%" in note and "0.15 V dead zone" in note and "15 N Coulomb" in note
