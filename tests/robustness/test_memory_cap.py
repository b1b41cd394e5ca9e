"""The memory cap a run has when ``--max-memory-per-run`` is not given: the
share of the memory this process may use, the machine's or, in a container,
its limit, split between the workers."""

import os

import pytest

from hpm.analysis.execution import workers
from hpm.analysis.execution.workers import MEMORY_SHARE, default_memory_cap_MiB

PHYSICAL_MIB = os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE") / 2**20


@pytest.fixture
def limits(tmp_path, monkeypatch):
    """Write a cgroup v2 and a v1 limit file (None: absent)."""
    v2, v1 = tmp_path / "memory.max", tmp_path / "memory.limit_in_bytes"
    monkeypatch.setattr(workers, "CGROUP_LIMITS", (str(v2), str(v1)))

    def write(two, one):
        for path, text in ((v2, two), (v1, one)):
            path.unlink(missing_ok=True)
            if text is not None:
                path.write_text(text + "\n")
    return write


def test_a_containers_limit_is_the_machine(limits):
    limits("2147483648", None)  # cgroup v2: 2 GiB
    assert default_memory_cap_MiB(2) == int(2048 * MEMORY_SHARE / 2)
    limits(None, "1073741824")  # cgroup v1: 1 GiB
    assert default_memory_cap_MiB(1) == int(1024 * MEMORY_SHARE)


@pytest.mark.parametrize("two, one", [(None, None), ("max", None),
                                      (None, "9223372036854771712")],
                         ids=["no cgroup", "v2 without a limit", "v1 without a limit"])
def test_without_a_limit_the_machines_memory(limits, two, one):
    limits(two, one)
    assert default_memory_cap_MiB(4) == int(PHYSICAL_MIB * MEMORY_SHARE / 4)
