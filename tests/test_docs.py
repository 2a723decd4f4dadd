"""Docs that run: every fenced code block of README.md, docs/*.md and the READMEs of examples/ and
studies/, pasted into a fresh shell.

Each block runs on its own in a new interpreter (Python) or shell (bash), in an empty folder, as
a reader would paste it. A block marked ``<!-- not run: why -->`` on the line before it is not
run (the reason is required); ``<!-- test: A => B; C => D -->`` runs it with those texts replaced
(a long search shortened: ``budget=30000 => budget=3``). Any other kind of block must be marked.
"""
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
FILES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md")), ROOT / "examples" / "README.md",
         *sorted((ROOT / "studies").glob("**/README.md"))]
BLOCK = re.compile(r"(?:<!--\s*(not run|test):([^\n]*?)-->\n)?```([\w{}-]*)\n(.*?)```", re.S)  # a marker is one line


def blocks():
    for path in FILES:
        text = path.read_text()
        for match in BLOCK.finditer(text):
            if match.group(3).startswith("{"):  # a MyST directive of the site ({toctree}), not code
                continue
            line = text[:match.start(3) if match.group(1) else match.start()].count("\n") + 1
            long = "bsr-gym robustness" in match.group(4)  # a held-out set played: tens of seconds
            yield pytest.param(path, *match.groups(), id=f"{path.relative_to(ROOT)}:{line}", marks=[pytest.mark.long] if long else [])


@pytest.mark.parametrize("path, mark, note, language, code", list(blocks()))
def test_code_block(path, mark, note, language, code, tmp_path):
    if mark == "not run":
        assert note.strip(), f"{path.name}: say why a block is not run"
        pytest.skip(f"marked not run: {note.strip()}")
    for pair in (note or "").split(";"):
        if "=>" in pair:
            old, new = (part.strip() for part in pair.split("=>"))
            assert old in code, f"{path.name}: the test marker replaces {old!r}, which the block does not hold"
            code = code.replace(old, new)
    assert language in ("python", "bash"), f"{path.name}: a {language or 'plain'} block must be marked not run"
    env = {**os.environ, "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}", "MPLBACKEND": "Agg"}
    if language == "python":
        (tmp_path / "snippet.py").write_text(code)
        command = [sys.executable, "snippet.py"]
    else:
        command = ["bash", "-euo", "pipefail", "-c", code]
    out = subprocess.run(command, cwd=tmp_path, capture_output=True, text=True, timeout=600, env=env)
    assert out.returncode == 0, f"{path.name} block failed:\n{code}\n--- stderr ---\n{out.stderr[-3000:]}"


def test_a_marker_is_read_from_the_line_before_its_block_only():
    text = ("A block that cannot run says so, `<!-- not run: why -->`, in prose.\n\n"
            "<!-- not run: its own reason -->\n```bash\nexit 1\n```\n\n```python\nprint(1)\n```\n")
    found = [match.groups() for match in BLOCK.finditer(text)]
    assert found == [("not run", " its own reason ", "bash", "exit 1\n"), (None, None, "python", "print(1)\n")]
