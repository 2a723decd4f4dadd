"""tests/plant_bugs.py stays runnable: every planted bug still finds the line it changes."""
from pathlib import Path

import pytest

from tests.plant_bugs import MUTANTS, ROOT


@pytest.mark.parametrize("mutant", MUTANTS, ids=[m.name for m in MUTANTS])
def test_every_mutant_applies_exactly_once(mutant):
    """A refactor that moves a mutant's line (moving the task registry did) would otherwise
    be found only by the next full run of plant_bugs.py, minutes in."""
    assert (ROOT / mutant.path).read_text().count(mutant.old) == 1, f"update the mutant {mutant.name}"
    assert all(Path(ROOT / test.split("::")[0]).exists() for test in mutant.tests)
