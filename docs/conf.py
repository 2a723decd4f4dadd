"""Sphinx configuration of the bsr-gym user guide: MyST Markdown pages, the furo theme (the
Farama projects' stack), and one reference page per env id generated from the registry.

    sphinx-build -W -b html docs docs/_build/html
"""
import importlib.util
from pathlib import Path

project = "bsr-gym"
author = "the bsr-gym developers"
extensions = ["myst_parser"]
source_suffix = {".md": "markdown"}
root_doc = "index"
exclude_patterns = ["_build", "README.md"]
html_theme = "furo"
html_title = "bsr-gym"
myst_heading_anchors = 3  # links to a section by its title's slug
suppress_warnings = ["myst.header"]  # several pages stack chapters of their own (# headings) on one page


def setup(app):
    """The env reference (_ext/env_reference.py), loaded from its file: this site's own extension."""
    spec = importlib.util.spec_from_file_location("env_reference", Path(__file__).parent / "_ext" / "env_reference.py")
    env_reference = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(env_reference)
    return env_reference.setup(app)
