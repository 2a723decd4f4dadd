"""The installed package: one top-level name, no import cycles, one registry of SB3 agents."""
import ast
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
SOURCES = [p for folder in ("bsr_gym", "optimizers", "tests", "examples", "benchmarks") for p in (ROOT / folder).rglob("*.py")]


def _imports(path: Path) -> set[str]:
    names = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.add(node.module)
    return names


def test_nothing_imports_a_top_level_optimizers_package():
    # a top-level `optimizers` would be an unrelated package of that name from the public index
    offenders = [str(p.relative_to(ROOT)) for p in SOURCES
                 if any(name == "optimizers" or name.startswith("optimizers.") for name in _imports(p))]
    assert not offenders, offenders
    # nor does code written into scripts by tests, or shown in the docs
    pattern = re.compile(r"(?:^|\\n|;)[ \t]*import optimizers\b|(?<![\w.])from optimizers\b", re.M)
    texts = [*SOURCES, ROOT / "README.md", *(ROOT / "docs").glob("*.md")]
    offenders = [str(p.relative_to(ROOT)) for p in texts if p != Path(__file__).resolve() and pattern.search(p.read_text())]
    assert not offenders, offenders


def test_optimizers_install_inside_bsr_gym_and_import_from_anywhere(tmp_path):
    code = ("import importlib.util, bsr_gym.optimizers as o; print(o.__name__); "
            "print(importlib.util.find_spec('optimizers') is None)")
    out = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["bsr_gym.optimizers", "True"]


def test_the_search_and_per_step_drivers_do_not_import_each_other():
    folder = ROOT / "optimizers"
    driver, per_step = _imports(folder / "driver.py"), _imports(folder / "agents" / "per_step.py")
    # driver loads per_step only for a per-step twin; per_step takes Result from its own module
    assert "bsr_gym.optimizers.driver" not in per_step and "bsr_gym.optimizers.result" in per_step
    assert "bsr_gym.optimizers.result" in driver


def test_one_registry_names_the_sb3_agents_for_both_kinds_of_env():
    pytest.importorskip("stable_baselines3")
    from bsr_gym import optimizers
    from bsr_gym.optimizers.agents.sb3 import SB3Agent, sb3_agents

    agents = sb3_agents()
    assert set(agents) == {"ppo", "sac", "td3"} <= set(optimizers.available())
    for name, cls in agents.items():
        assert issubclass(cls, SB3Agent) and cls.defaults and cls.per_step_defaults, name


def test_every_package_folder_is_installed():
    """Every folder of code, and every folder of data (listed in package-data, so setuptools ships
    it without a warning), and nothing else."""
    listed, data = _pyproject_packages()
    found = {".".join(p.parent.relative_to(ROOT).parts) for p in (ROOT / "bsr_gym").rglob("__init__.py")}
    found |= {".".join(("bsr_gym", *p.parent.relative_to(ROOT).parts)) for p in (ROOT / "optimizers").rglob("*/__init__.py")}
    data_folders = set(data) - found
    assert all((ROOT / Path(*name.split("."))).is_dir() for name in data_folders), data_folders
    assert found | {"bsr_gym.optimizers"} | data_folders == set(listed), \
        "pyproject.toml [tool.setuptools] packages is out of date"


def _pyproject_packages() -> tuple[list[str], dict]:
    try:
        import tomllib
    except ModuleNotFoundError:  # Python 3.10
        pytest.skip("tomllib is Python 3.11+")
    setuptools = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    return setuptools["packages"], setuptools["package-data"]


def test_the_code_passes_the_repository_s_ruff_configuration():
    """pyproject.toml's [tool.ruff]: pyflakes, syntax, statements, line length, over every file."""
    import shutil
    import subprocess
    import sys

    if shutil.which("ruff", path=str(Path(sys.executable).parent)) is None:
        pytest.skip("ruff is not installed (the test extra installs it)")
    done = subprocess.run([sys.executable, "-m", "ruff", "check", "--no-cache", str(ROOT)], capture_output=True, text=True)
    assert done.returncode == 0, done.stdout[-3000:]


def _tracked(*patterns: str) -> list[Path]:
    import subprocess

    try:
        listed = subprocess.run(["git", "ls-files", *patterns], cwd=ROOT, capture_output=True, text=True, check=True)
    except (OSError, subprocess.CalledProcessError):
        pytest.skip("not a git checkout")
    return [ROOT / name for name in listed.stdout.split()]


def test_only_studies_put_folders_on_the_import_path():
    """The package, its tests, benchmarks, examples and docs import by name or by file, never by
    editing ``sys.path``; a study's scripts import the modules of their own folder, as Python does."""
    import re

    edits = re.compile(r"sys\.path\.(insert|append)")
    found = [str(path.relative_to(ROOT)) for path in _tracked("*.py")
             if path.relative_to(ROOT).parts[0] != "studies" and edits.search(path.read_text())]
    assert found == [], found


def test_no_file_speaks_of_how_the_work_went():
    """Docs, code, data and tests speak of the project, its versions and commits: no numbered work
    sessions (pytest's own "session" scope and hooks are pytest's words)."""
    import re

    said = re.compile(r"\bsessions?\b(?!\s*[\"'=)])", re.I)
    pytest_words = re.compile(r"scope=\"session\"|pytest_session\w*|session\)|\bsession\b\s*[,:]|tmp_path_factory")
    found = []
    for path in _tracked("*.md", "*.py", "*.json", "*.toml"):
        if "results" in path.parts or path == Path(__file__).resolve():  # the study records; this test's own words
            continue
        for number, line in enumerate(path.read_text(errors="replace").splitlines(), 1):
            if said.search(pytest_words.sub("", line)):
                found.append(f"{path.relative_to(ROOT)}:{number}: {line.strip()[:80]}")
    assert found == [], found
