"""Documentation that runs: the code blocks of the docs, executed as a reader would paste them."""
import re
import subprocess
import sys
from pathlib import Path

DOCS = Path(__file__).resolve().parent.parent / "docs"


def python_blocks(path: Path) -> list[str]:
    return re.findall(r"```python\n(.*?)```", path.read_text(), flags=re.S)


def test_the_plugin_example_works_as_written(tmp_path):
    """docs/optimizers.md: a plug-in written from the docs alone works first time."""
    block = next(b for b in python_blocks(DOCS / "optimizers.md") if "class RandomRestartClimber" in b)
    script = tmp_path / "plugin.py"
    script.write_text(block)
    out = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    best, rows = out.stdout.split()
    assert float(best) > -1 and int(rows) == 40
