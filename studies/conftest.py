"""What the studies' tests share: a script of a study run as a user runs it."""
from pathlib import Path

import pytest

from tests import cli_process


@pytest.fixture
def refuses():
    """``refuses(script, args, named)``: the script exits 2 with one line on stderr naming ``named``."""
    def check(script: Path, args: list[str], named: str) -> None:
        done = cli_process.python(script, *args)
        assert done.returncode == 2 and named in done.stderr and len(done.stderr.strip().splitlines()) == 1, (
            script.name, args, done.stderr)
    return check
