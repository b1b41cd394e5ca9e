"""Dask's dashboard on request: served on loopback unless told otherwise, its
address printed, refused where there is no Dask."""

from __future__ import annotations

import re
import urllib.request

import pytest

from hpm.analysis.cli.main import main
from hpm.analysis.execution.executors import open_executor


@pytest.mark.xdist_group(name="both_cores")  # a Dask cluster
def test_a_local_cluster_serves_its_dashboard_where_it_says(capsys):
    pytest.importorskip("bokeh")
    with open_executor(dask_local=1, dashboard="127.0.0.1:0", timeout_s=60) as executor:
        assert executor.submit(pow, 2, 10).result(timeout=60) == 1024
        line = capsys.readouterr().err.strip()
        found = re.fullmatch(r"Dask dashboard: (http://127\.0\.0\.1:(\d+)/status)", line)
        assert found, line
        assert int(found.group(2)) > 0
        with urllib.request.urlopen(found.group(1), timeout=30) as page:
            assert page.status == 200 and b"bokeh" in page.read().lower()


@pytest.mark.parametrize("argv, named", [
    (["--jobs", "1", "--dashboard"], "--dashboard: needs --dask-local"),
    (["--dask-local", "1", "--dashboard", "8787"], "--dashboard = '8787': must be HOST:PORT, the port"),
    (["--dask-local", "1", "--dashboard", "localhost:99999"], "the port in [0, 65535]"),
])
def test_a_dashboard_without_dask_or_an_address_is_refused(tmp_path, capsys, argv, named):
    assert main(["sweep", "monte_carlo", *argv, "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert named in err and len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / "o").exists()
