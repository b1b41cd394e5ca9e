import json

import numpy as np

from hpm.analysis.cli.main import main
from hpm.plant.parameters import GRAVITY, Rig


def test_workspace_report(tmp_path):
    assert main(["workspace", "--out", str(tmp_path)]) == 0
    summary = json.loads((tmp_path / "workspace_paper.json").read_text())
    rig = Rig()
    hand = ((rig.platform.mass_kg + rig.payload.mass_kg) * GRAVITY / 3
            + rig.leg.piston_mass_kg * GRAVITY - rig.support.counterbalance_force_N / 3)
    np.testing.assert_allclose(summary["home_holding_force_N"], [hand] * 3, rtol=1e-12)
    for data in summary["trajectories"].values():
        # Trajectory 1 sweeps beta by 10 deg and z 600-700 mm: legs within the stroke.
        assert 0.5 < min(data["min_length_m"]) and max(data["max_length_m"]) < 0.9
        assert data["min_det_jacobian"] > 0.39
        low, high = data["holding_force_range_N"]
        assert all(lo < 100.0 < hi for lo, hi in zip(low, high))
    assert (tmp_path / "workspace_paper.png").stat().st_size > 10_000
