import pytest

from hpm.analysis.execution.executors import ProcessExecutor


@pytest.fixture(scope="module")
def executor():
    """Two worker processes, the machine's cores, for a module's fits."""
    pool = ProcessExecutor(2)
    yield pool
    pool.shutdown()
