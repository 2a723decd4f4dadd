"""The user guide builds as a site (Sphinx, MyST, furo) with warnings as errors, and its env
reference has a page per registered env, written from the registry."""
import shutil
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import pytest

import bsr_gym  # noqa: F401  (registers the ids the reference is checked against)

DOCS = Path(__file__).resolve().parents[1] / "docs"


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    pytest.importorskip("sphinx")
    pytest.importorskip("myst_parser")
    pytest.importorskip("furo")
    source = tmp_path_factory.mktemp("docs") / "docs"
    shutil.copytree(DOCS, source, ignore=shutil.ignore_patterns("_build", "reference"))  # the repository's docs/ stays as it is
    out = source.parent / "html"
    done = subprocess.run([sys.executable, "-m", "sphinx", "-W", "--keep-going", "-q", "-b", "html", str(source), str(out)],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-4000:]
    return source, out


def test_every_page_of_the_guide_is_in_the_site(site):
    _, out = site
    pages = {path.stem for path in DOCS.glob("*.md")} - {"README"}
    assert pages <= {path.stem for path in out.glob("*.html")}


def test_the_env_reference_has_a_page_per_env_with_its_versions_spaces_and_history(site):
    source, out = site
    names = {env_id.split("/", 1)[1].rsplit("-v", 1)[0] for env_id in gym.registry if env_id.startswith("BSR/")}
    assert {path.stem for path in (out / "reference").glob("*.html")} == names | {"index"}
    rex = (source / "reference" / "RexWalkControl.md").read_text()
    assert "`BSR/RexWalkControl-v0`, `BSR/RexWalkControl-v1`" in rex and "Box(-1.0, 1.0, (20,), float32)" in rex
    assert "### Version History" in rex and "command_tau" in rex
    bob = (source / "reference" / "BobBiped.md").read_text()  # his keywords by group, as his id makes them
    assert "| `ControllerOptions` | `controller='sensor'`, `n_rules=None`, `t_per=None` |" in bob
    assert "`EpisodeOptions`" in bob and "`OutputOptions`" in bob
    jump = (source / "reference" / "MrJelloJump.md").read_text()
    assert "lowest mass clears the ground by half a side length" in jump and "`jello-jump`" in jump
    assert "ControllerOptions" not in jump  # a mass-spring env's keywords are not grouped
