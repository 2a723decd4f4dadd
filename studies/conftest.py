"""What the studies' tests share: a script of a study run as a user runs it."""
import subprocess
import sys
from pathlib import Path

import pytest


@pytest.fixture
def refuses():
    """``refuses(script, args, named)``: the script exits 2 with one line on stderr naming ``named``."""
    def check(script: Path, args: list[str], named: str) -> None:
        done = subprocess.run([sys.executable, str(script), *args], capture_output=True, text=True)
        assert done.returncode == 2 and named in done.stderr and len(done.stderr.strip().splitlines()) == 1, (
            script.name, args, done.stderr)
    return check
