"""What every test of the repository shares, those of tests/ and of studies/."""
import os

import pytest


@pytest.fixture(autouse=True, scope="session")
def _sb3_logs_in_the_tests_temp(tmp_path_factory):
    """SB3 makes a logger folder in the system's temp dir at every ``learn()`` of a model given no
    logger (the README's snippet and examples/04 make theirs so): the tests' go into pytest's temp,
    which it cleans. bsr-gym's own agents make none (tests/test_run_safety.py, without this)."""
    os.environ["SB3_LOGDIR"] = str(tmp_path_factory.mktemp("sb3-logs"))
