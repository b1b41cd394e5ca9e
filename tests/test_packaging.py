"""The package as a user gets it: one wheel, one import name, data inside."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import sysconfig
import venv
import zipfile
from pathlib import Path

import pytest

# Starts worker processes on both cores: never beside another test that does.
pytestmark = pytest.mark.xdist_group(name="both_cores")

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("wheel")
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--quiet", "-w", str(out),
                    str(ROOT)], check=True, timeout=300, capture_output=True)
    (path,) = out.glob("hpm_drake-*.whl")
    return path


def test_wheel_has_one_top_level_name_and_its_data(wheel):
    names = zipfile.ZipFile(wheel).namelist()
    top = {name.split("/")[0] for name in names if ".dist-info/" not in name}
    assert top == {"hpm"}
    for scenario in ("paper", "paper_literal", "realistic", "fitted", "hexapod"):
        assert f"hpm/scenarios/{scenario}.yaml" in names
    assert "hpm/scenarios/uncertainty/paper.yaml" in names
    for motion in ("heave", "roll_yaw", "sway"):
        assert f"hpm/scenarios/motions/{motion}.yaml" in names
    assert "hpm/sweeps/monte_carlo.yaml" in names
    for target in ("targets/example_logs.yaml", "targets/candidates_logs.yaml",
                   "targets/logs/a_1.csv", "targets/logs/synthetic_rig.yaml"):
        assert f"hpm/{target}" in names
    for package in ("plant", "systems", "diagrams", "analysis"):
        assert f"hpm/{package}/__init__.py" in names
    assert any(name.endswith(".dist-info/licenses/LICENSE") for name in names)
    assert not any(name.startswith("hpm/tests/") for name in names)


def test_wheel_runs_outside_the_checkout(wheel, tmp_path):
    env_dir = tmp_path / "env"
    # No pip of its own (ensurepip was most of the set-up): this one installs into it.
    venv.create(env_dir, with_pip=False)
    python = env_dir / "bin" / "python"
    # Reuse the test environment's dependencies without its editable hpm:
    # a plain path line, whose own .pth files are not processed.
    purelib = Path(subprocess.run([str(python), "-c", "import sysconfig; print("
                                   "sysconfig.get_paths()['purelib'])"], check=True,
                                  capture_output=True, text=True).stdout.strip())
    (purelib / "test_deps.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    subprocess.run([sys.executable, "-m", "pip", "--python", str(python), "install", "--no-deps",
                    "--quiet", str(wheel)], check=True, timeout=300, capture_output=True)
    work = tmp_path / "elsewhere"
    work.mkdir()
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    where = subprocess.run([str(python), "-c", "import hpm; print(hpm.__file__)"], cwd=work,
                           env=env, check=True, capture_output=True, text=True).stdout.strip()
    assert Path(where).is_relative_to(env_dir), where
    done = subprocess.run([str(env_dir / "bin" / "hpm"), "simulate", "--controller", "a",
                           "--trajectory", "1", "--duration", "0.5", "--out", "run"],
                          cwd=work, env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    metrics = json.loads((work / "run" / "metrics.json").read_text())
    assert len(metrics["iae_mm_s"]) == 3
    # a shipped sweep by name: one sample of 0.5 s runs, every controller on both paths
    done = subprocess.run([str(env_dir / "bin" / "hpm"), "sweep", "monte_carlo", "--samples", "1",
                           "--duration", "0.5", "--jobs", "2", "--out", "mc"],
                          cwd=work, env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert (work / "mc" / "results.parquet").is_file() and (work / "mc" / "summary.html").is_file()
