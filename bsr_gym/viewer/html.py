"""One self-contained HTML file per scene: three.js, the viewer and the scene's data inlined.

The file opens offline in any browser (nothing is fetched when it is viewed): three.js ships
inside the package as one bundle (``static/three.bundle.min.js``, built from the npm registry's
``three`` by ``vendor/``'s ``npm run build``), beside the viewer's own script and style.
"""
from __future__ import annotations

import html
import json
import os
from importlib import resources
from pathlib import Path
from typing import Any

STATIC = ("three.bundle.min.js", "viewer.js", "viewer.css")


def static_text(name: str) -> str:
    """A file of the viewer's ``static`` folder (the studio serves the same files)."""
    if name not in STATIC:
        raise ValueError(f"unknown viewer file {name!r}; valid: {', '.join(STATIC)}")
    return resources.files("bsr_gym.viewer").joinpath("static", name).read_text(encoding="utf-8")


def _inline(text: str) -> str:
    # "</" would end the <script> or <style> element early; in JS and CSS "<\/" means the same
    return text.replace("</", "<\\/")


# JSON inside a <script> element: "<" and ">" (so no "</script>", "<!--" or "<script" can change the
# HTML parser's state), "&" and the two line separators JavaScript once read as line ends, escaped
_SCRIPT_ESCAPES = {"<": "\\u003c", ">": "\\u003e", "&": "\\u0026", "\u2028": "\\u2028", "\u2029": "\\u2029"}


def json_for_script(value: Any) -> str:
    """``value`` as JSON text that is safe inside an HTML ``<script>`` element, whatever its strings hold."""
    text = json.dumps(value, separators=(",", ":"), allow_nan=False)
    return text.translate(str.maketrans(_SCRIPT_ESCAPES))


def viewer_html(scene: dict[str, Any]) -> str:
    """The HTML text of the viewer showing ``scene`` (:func:`bsr_gym.viewer.scene.motion_scene`)."""
    title = html.escape(str(scene.get("title", "motion")))
    data = json_for_script(scene)
    return (f"<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<title>{title} - bsr-gym</title>\n"
            f"<style>{static_text('viewer.css')}</style>\n</head>\n<body>\n<div id=\"viewer\"></div>\n"
            f"<script>{_inline(static_text('three.bundle.min.js'))}</script>\n"
            f"<script>{_inline(static_text('viewer.js'))}</script>\n"
            f"<script>window.bsrViewer = new BSRViewer(document.getElementById(\"viewer\"));\n"
            f"window.bsrViewer.load({data});</script>\n</body>\n</html>\n")


def write_html(scene: dict[str, Any], path: str | os.PathLike) -> Path:
    """Write the viewer of ``scene`` to ``path`` (an ``.html`` file) and return the path."""
    path = Path(path)
    if path.suffix.lower() not in (".html", ".htm"):
        raise ValueError(f"the viewer is an .html file, got {path}")
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(viewer_html(scene), encoding="utf-8")
    return path
