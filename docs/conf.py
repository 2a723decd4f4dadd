"""Sphinx configuration of the bsr-gym user guide: MyST Markdown pages, the furo theme (the
Farama projects' stack), and one reference page per env id generated from the registry.

    sphinx-build -W -b html docs docs/_build/html
"""
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent / "_ext"))  # env_reference, this site's own extension

project = "bsr-gym"
author = "the bsr-gym developers"
extensions = ["myst_parser", "env_reference"]
source_suffix = {".md": "markdown"}
root_doc = "index"
exclude_patterns = ["_build", "README.md"]
html_theme = "furo"
html_title = "bsr-gym"
myst_heading_anchors = 3  # links to a section by its title's slug
suppress_warnings = ["myst.header"]  # several pages stack chapters of their own (# headings) on one page
