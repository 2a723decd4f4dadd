"""``bsr-gym studio``: a local web app that strings controllers together on a timeline and plays them.

The paper's animation editor (its future work): pick shipped controllers or the best of your run
folders, put them in order (walk, turn, walk), and the server simulates the composition with the
prelude semantics of ``bsr-gym compose`` (each segment starts where the one before left the
figure) and sends the scene to the viewer (:mod:`bsr_gym.viewer.static`). A segment's motion
depends only on the controllers up to it, so each is simulated once per prefix and cached: a
composition that extends one already seen costs only its new segments. Saved compositions are
JSON files (``{"composition": [names]}``) that ``bsr-gym compose --composition FILE`` replays.

Flask (the ``studio`` extra) serves it, on 127.0.0.1 by default. Bad requests get a JSON error
and a 4xx status: 400 malformed, 404 unknown controller or path, 422 controllers that cannot play
one after another; the page shows the message.
"""
from __future__ import annotations

import hashlib
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from bsr_gym.envs import is_articulated
from bsr_gym.viewer.html import STATIC, static_text
from bsr_gym.viewer.scene import Segment, articulated_play, assemble, motion_scene

COMPOSITION_KEY = "composition"
MAX_SEGMENTS = 32


class StudioError(Exception):
    """A request the studio refuses: ``status`` is the HTTP status (4xx) and the message says why."""

    def __init__(self, status: int, message: str) -> None:
        super().__init__(message)
        self.status = status


@dataclass(frozen=True)
class Entry:
    """A controller the studio offers: a shipped one or the best of a run folder."""

    name: str
    source: str  # "shipped" or "run"
    env_id: str
    character: str
    controller: str
    articulated: bool

    def as_dict(self) -> dict[str, Any]:
        return {"name": self.name, "source": self.source, "env_id": self.env_id, "character": self.character,
                "controller": self.controller, "articulated": self.articulated}


def read_composition(data: Any) -> list[str]:
    """The controller names of a composition (the parsed JSON of a saved file or of a request),
    or a ValueError saying what the expected form is."""
    expected = f'{{"{COMPOSITION_KEY}": ["rex-walk", "rex-turn", ...]}} (controller names, in order)'
    names = data.get(COMPOSITION_KEY) if isinstance(data, dict) else None
    if not isinstance(names, list) or not names or not all(isinstance(n, str) and n for n in names):
        raise ValueError(f"a composition is {expected}; got {str(data)[:120]}")
    if len(names) > MAX_SEGMENTS:
        raise ValueError(f"a composition has at most {MAX_SEGMENTS} controllers, got {len(names)}")
    return names


class Library:
    """The controllers on offer: every shipped one, and every run folder under ``runs`` (as
    ``runs/NAME``) whose best is a controller vector."""

    def __init__(self, runs: Path | None = None) -> None:
        self.runs = None if runs is None else Path(runs)

    def entries(self) -> list[Entry]:
        from bsr_gym import pretrained

        out = []
        for name in pretrained.names():
            shipped = pretrained.load(name)
            out.append(self._entry(name, "shipped", shipped.env_id, shipped.env_kwargs))
        for folder in self._run_folders():
            try:
                env_id, _, kwargs = self.resolve(f"runs/{folder.name}")
            except (ValueError, StudioError):
                continue  # a folder without a finished controller vector (a per-step agent, a broken run)
            out.append(self._entry(f"runs/{folder.name}", "run", env_id, kwargs))
        return out

    @staticmethod
    def _entry(name: str, source: str, env_id: str, kwargs: dict) -> Entry:
        made = {**gym.spec(env_id).kwargs, **kwargs}
        character = made.get("character", "mr_jello")
        return Entry(name, source, env_id, character if isinstance(character, str) else "custom",
                     str(made.get("controller", "time")), is_articulated(env_id))

    def _run_folders(self) -> list[Path]:
        if self.runs is None or not self.runs.is_dir():
            return []
        return sorted(f for f in self.runs.iterdir() if (f / "config.json").is_file() and (f / "best.json").is_file())

    def resolve(self, name: str) -> tuple[str, np.ndarray, dict]:
        """(env id, vector, env kwargs) of a controller on offer, or StudioError 404."""
        from bsr_gym import pretrained
        from bsr_gym.sources import controller_source

        if name in pretrained.names():
            return controller_source(name, None)
        prefix, _, folder = name.partition("/")
        offered = {f.name: f for f in self._run_folders()}  # only names listed: no path leads elsewhere
        if prefix == "runs" and folder in offered:
            return controller_source(str(offered[folder]), None)
        raise StudioError(404, f"unknown controller {name!r}: neither shipped ({', '.join(pretrained.names())}) "
                               f"nor a run folder of {self.runs or 'this studio (start it with --runs DIR)'}")


class Composer:
    """Compositions simulated into scenes, each segment cached by the controllers up to it."""

    def __init__(self, library: Library) -> None:
        self.library = library
        self._plays: dict[tuple, dict] = {}
        self._lock = threading.Lock()  # one simulation at a time: PyBullet clients are not shared across threads

    def compose(self, names: list[str]) -> dict[str, Any]:
        """The scene of ``names`` played one after another, with ``timing``: seconds spent and
        how many segments had to be simulated (the others came from the cache)."""
        from bsr_gym.sources import check_composable

        sources = [self.library.resolve(name) for name in names]
        started = time.perf_counter()
        if len(names) == 1 and not is_articulated(sources[0][0]):
            env_id, x, kwargs = sources[0]
            with self._lock:
                scene = motion_scene([Segment(names[0], env_id, x, kwargs)])
            return {**scene, "timing": {"seconds": time.perf_counter() - started, "simulated": 1}}
        try:
            check_composable(names, sources)
        except ValueError as error:
            raise StudioError(422, str(error)) from None
        plays, prelude, key, simulated = [], [], (), 0
        with self._lock:
            for name, (env_id, x, kwargs) in zip(names, sources):
                key += ((env_id, hashlib.sha256(np.asarray(x, float).tobytes()).hexdigest(), repr(sorted(
                    (k, v) for k, v in kwargs.items() if k != "prelude"))),)
                if key not in self._plays:
                    self._plays[key] = articulated_play(Segment(name, env_id, x, kwargs), prelude)
                    simulated += 1
                play = self._plays[key]
                plays.append({**play, "segment": {**play["segment"], "label": name}})
                prelude.append(np.asarray(x, float))
        scene = assemble(plays, " + ".join(names))
        return {**scene, "timing": {"seconds": time.perf_counter() - started, "simulated": simulated}}


STUDIO_PAGE = """<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<title>bsr-gym studio</title>
<link rel="stylesheet" href="static/viewer.css">
<link rel="stylesheet" href="static/studio.css">
</head>
<body>
<aside id="studio">
  <h1>bsr-gym studio</h1>
  <label>Figure <select id="character"></select></label>
  <h2>Controllers</h2>
  <ul id="library"></ul>
  <h2>Timeline</h2>
  <ol id="timeline"></ol>
  <div class="buttons">
    <button id="compose" type="button">Simulate and play</button>
    <button id="clear" type="button">Clear</button>
    <button id="save" type="button">Save</button>
  </div>
  <p id="status" role="status"></p>
  <p id="error" role="alert"></p>
</aside>
<main id="viewer"></main>
<script src="static/three.bundle.min.js"></script>
<script src="static/viewer.js"></script>
<script src="static/studio.js"></script>
</body>
</html>
"""
STUDIO_STATIC = (*STATIC, "studio.js", "studio.css")
_TYPES = {".js": "text/javascript", ".css": "text/css"}


def create_app(runs: Path | None = None):
    """The studio's Flask app (``runs``: a folder of run folders to offer besides the shipped controllers)."""
    from importlib import resources

    from flask import Flask, Response, jsonify, request
    from werkzeug.exceptions import HTTPException

    app = Flask("bsr_gym.viewer.studio", static_folder=None)  # its files are served below, from the package
    app.json.sort_keys = False  # a scene's keys in the order the viewer shows them
    library = Library(runs)
    composer = Composer(library)
    app.config["composer"] = composer

    @app.errorhandler(StudioError)
    def refused(error: StudioError):
        return jsonify(error=str(error)), error.status

    @app.errorhandler(HTTPException)
    def http_error(error: HTTPException):
        return jsonify(error=f"{error.code} {error.name}: {error.description}"), error.code

    @app.get("/")
    def page():
        return Response(STUDIO_PAGE, mimetype="text/html")

    @app.get("/static/<name>")
    def static_file(name: str):
        if name not in STUDIO_STATIC:
            raise StudioError(404, f"no such file {name!r}")
        text = (static_text(name) if name in STATIC else
                resources.files("bsr_gym.viewer").joinpath("static", name).read_text(encoding="utf-8"))
        return Response(text, mimetype=_TYPES[Path(name).suffix])

    @app.get("/favicon.ico")
    def favicon():
        return Response(status=204)

    @app.get("/api/controllers")
    def controllers():
        return jsonify(controllers=[entry.as_dict() for entry in library.entries()])

    @app.post("/api/compose")
    def compose():
        data = request.get_json(silent=True)
        if data is None:
            raise StudioError(400, "the request body must be JSON: "
                                   f'{{"{COMPOSITION_KEY}": ["rex-walk", "rex-turn", ...]}}')
        try:
            names = read_composition(data)
        except ValueError as error:
            raise StudioError(400, str(error)) from None
        try:
            return jsonify(composer.compose(names))
        except ValueError as error:  # a controller that cannot be played (a broken run folder)
            raise StudioError(422, str(error)) from None

    return app


def serve(runs: Path | None, host: str, port: int) -> None:
    """Serve the studio until interrupted (one request at a time simulates; listing is not blocked)."""
    from werkzeug.serving import make_server

    server = make_server(host, port, create_app(runs), threaded=True)
    print(f"bsr-gym studio on http://{host}:{server.server_port}/ (Ctrl-C stops it)", flush=True)
    try:
        server.serve_forever()
    except KeyboardInterrupt:
        pass
    finally:
        server.server_close()
