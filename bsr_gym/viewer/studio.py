"""``bsr-gym studio``: a local web app that strings controllers together on a timeline and plays them.

The paper's animation editor (its future work): pick shipped controllers or the best of your run
folders, put them in order (walk, turn, walk), and the server simulates the composition with the
prelude semantics of ``bsr-gym compose`` (each segment starts where the one before left the
figure) and sends the scene to the viewer (:mod:`bsr_gym.viewer.static`). A segment's motion
depends only on the controllers up to it, so each is simulated once per prefix and cached: a
composition that extends one already seen costs only its new segments. Saved compositions are
JSON files (``{"composition": [names]}``) that ``bsr-gym compose --composition FILE`` replays.

Flask (the ``studio`` extra) serves it, on 127.0.0.1 by default, to its own page only:

- a request whose ``Host`` is not this machine's loopback name (or the ``--host`` it listens on),
  or whose ``Origin`` is another site, is refused (403), so no web page, not even one whose name
  was rebound to 127.0.0.1, can drive it;
- request bodies are at most :data:`MAX_BODY` bytes (413) and JSON at most 64 deep (400);
- one composition simulates at a time; at most :data:`MAX_WAITING` wait for their turn, each at
  most :data:`MAX_WAIT` seconds, and the rest are answered 503 (busy) at once;
- the cache of simulated segments keeps the :data:`MAX_CACHED` most recently used;
- a run folder that cannot be played (a broken file, an unknown env, env keywords from a file
  such as ``gui``, a symbolic link out of ``--runs``) is listed as unplayable with its reason.

Bad requests get a JSON error and a 4xx status: 400 malformed, 403 another site, 404 unknown
controller or path, 413 too large, 422 controllers that cannot play one after another, 503 busy;
the page shows the message.
"""
from __future__ import annotations

import collections
import contextlib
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
MAX_BODY = 64 * 1024  # bytes of a request body: a composition of 32 names is well under 2 KB
MAX_WAITING = 4  # compositions that may wait for the simulator while one runs; more are answered 503
MAX_WAIT = 60.0  # seconds a composition waits for the simulator before it is answered 503
MAX_CACHED = 128  # simulated segments kept (least recently used dropped first)
LOOPBACK = ("127.0.0.1", "localhost", "::1")


class StudioError(Exception):
    """A request the studio refuses: ``status`` is the HTTP status (4xx) and the message says why."""

    def __init__(self, status: int, message: str) -> None:
        super().__init__(message)
        self.status = status


@dataclass(frozen=True)
class Entry:
    """A controller the studio offers: a shipped one or the best of a run folder (``unplayable``:
    why that folder cannot be played, or "" for one that can)."""

    name: str
    source: str  # "shipped" or "run"
    env_id: str
    character: str
    controller: str
    articulated: bool
    unplayable: str = ""

    def as_dict(self) -> dict[str, Any]:
        playable = {"name": self.name, "source": self.source, "env_id": self.env_id, "character": self.character,
                    "controller": self.controller, "articulated": self.articulated}
        return {**playable, "unplayable": self.unplayable} if self.unplayable else playable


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
            name = f"runs/{folder.name}"
            try:
                env_id, _, kwargs = self.resolve(name)
                out.append(self._entry(name, "run", env_id, kwargs))
            except (ValueError, StudioError) as error:  # an agent's run, a broken or foreign folder: listed, not played
                out.append(Entry(name, "run", "", "", "", False, unplayable=str(error)))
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
        return sorted(f for f in self.runs.iterdir() if (f / "config.json").exists() or f.is_symlink())

    def _inside(self, folder: Path) -> None:
        """A StudioError unless ``folder`` and the files a controller is read from are inside ``runs``
        (no symbolic link leads out of it)."""
        root = self.runs.resolve()
        for path in (folder, folder / "config.json", folder / "best.json"):
            if path.is_symlink() or not path.resolve().is_relative_to(root):
                raise StudioError(404, f"{path} is a symbolic link: the studio plays only folders inside {self.runs}")

    def resolve(self, name: str) -> tuple[str, np.ndarray, dict]:
        """(env id, vector, env kwargs) of a controller on offer, or StudioError 404."""
        from bsr_gym import pretrained
        from bsr_gym.sources import controller_source

        if name in pretrained.names():
            return controller_source(name, None)
        prefix, _, folder = name.partition("/")
        offered = {f.name: f for f in self._run_folders()}  # only names listed: no path leads elsewhere
        if prefix == "runs" and folder in offered:
            self._inside(offered[folder])
            return controller_source(str(offered[folder]), None)
        raise StudioError(404, f"unknown controller {name!r}: neither shipped ({', '.join(pretrained.names())}) "
                               f"nor a run folder of {self.runs or 'this studio (start it with --runs DIR)'}")


class Composer:
    """Compositions simulated into scenes, each segment cached by the controllers up to it (the
    :data:`MAX_CACHED` most recently used), one simulation at a time behind a bounded queue."""

    def __init__(self, library: Library, max_waiting: int = MAX_WAITING, max_wait: float = MAX_WAIT) -> None:
        self.library = library
        self._plays: collections.OrderedDict[tuple, dict] = collections.OrderedDict()
        self._lock = threading.Lock()  # one simulation at a time: PyBullet clients are not shared across threads
        self._turns = threading.BoundedSemaphore(max_waiting + 1)  # the one simulating and those waiting
        self.max_wait = max_wait

    @contextlib.contextmanager
    def _simulator(self):
        """The simulator, after the compositions before this one; StudioError 503 when too many wait
        already, or when the turn does not come within ``max_wait`` seconds."""
        if not self._turns.acquire(blocking=False):
            raise StudioError(503, "the studio is busy simulating other compositions; try again in a moment")
        try:
            if not self._lock.acquire(timeout=self.max_wait):
                raise StudioError(503, f"the studio was busy for {self.max_wait:g} s; try again in a moment")
            try:
                yield
            finally:
                self._lock.release()
        finally:
            self._turns.release()

    def _cached(self, key: tuple, make) -> tuple[dict, bool]:
        """The play cached under ``key``, or ``make()`` cached there (the least recently used dropped)."""
        if key in self._plays:
            self._plays.move_to_end(key)
            return self._plays[key], False
        play = self._plays[key] = make()
        while len(self._plays) > MAX_CACHED:
            self._plays.popitem(last=False)
        return play, True

    def compose(self, names: list[str]) -> dict[str, Any]:
        """The scene of ``names`` played one after another, with ``timing``: seconds spent and
        how many segments had to be simulated (the others came from the cache)."""
        from bsr_gym.sources import check_composable

        sources = [self.library.resolve(name) for name in names]
        started = time.perf_counter()
        if len(names) == 1 and not is_articulated(sources[0][0]):
            env_id, x, kwargs = sources[0]
            with self._simulator():
                scene = motion_scene([Segment(names[0], env_id, x, kwargs)])
            return {**scene, "timing": {"seconds": time.perf_counter() - started, "simulated": 1}}
        try:
            check_composable(names, sources)
        except ValueError as error:
            raise StudioError(422, str(error)) from None
        plays, prelude, key, simulated = [], [], (), 0
        with self._simulator():
            for name, (env_id, x, kwargs) in zip(names, sources):
                key += ((env_id, hashlib.sha256(np.asarray(x, float).tobytes()).hexdigest(), repr(sorted(
                    (k, v) for k, v in kwargs.items() if k != "prelude"))),)
                play, made = self._cached(key, lambda: articulated_play(Segment(name, env_id, x, kwargs), prelude))
                simulated += made
                plays.append({**play, "segment": {**play["segment"], "label": name}})
                prelude.append(np.asarray(x, float))
        scene = assemble(plays, " + ".join(names))
        return {**scene, "timing": {"seconds": time.perf_counter() - started, "simulated": simulated}}


def allowed_hosts(host: str) -> tuple[str, ...]:
    """The host names a request may name (its ``Host`` without the port): this machine's loopback
    names, and the address the studio listens on unless it is every address (0.0.0.0, ::)."""
    return LOOPBACK + (() if host in ("", "0.0.0.0", "::") or host in LOOPBACK else (host,))


def _host_name(host: str) -> str:
    """``host[:port]`` or ``[v6]:port`` without the port, lower case."""
    host = host.strip().lower()
    if host.startswith("["):
        return host[1:host.find("]")] if "]" in host else host
    return host.rsplit(":", 1)[0] if host.count(":") == 1 else host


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


def create_app(runs: Path | None = None, hosts: tuple[str, ...] = LOOPBACK, max_waiting: int = MAX_WAITING,
               max_wait: float = MAX_WAIT):
    """The studio's Flask app (``runs``: a folder of run folders to offer besides the shipped
    controllers; ``hosts``: the host names requests may name, :func:`allowed_hosts`)."""
    from importlib import resources

    from flask import Flask, Response, jsonify, request
    from werkzeug.exceptions import HTTPException

    app = Flask("bsr_gym.viewer.studio", static_folder=None)  # its files are served below, from the package
    app.json.sort_keys = False  # a scene's keys in the order the viewer shows them
    app.config["MAX_CONTENT_LENGTH"] = MAX_BODY
    library = Library(runs)
    composer = Composer(library, max_waiting, max_wait)
    app.config["composer"] = composer
    hosts = tuple(h.lower() for h in hosts)

    @app.before_request
    def own_page_only():
        """Refuse a request that names another host (DNS rebinding) or comes from another site's page."""
        if _host_name(request.host) not in hosts:
            raise StudioError(403, f"the studio answers requests to {', '.join(hosts)} only, not {request.host!r}")
        origin = request.headers.get("Origin")
        if origin is not None and origin.partition("://")[2].lower() != request.host.lower():
            raise StudioError(403, f"the studio answers its own page only, not one from {origin!r}")
        if request.headers.get("Sec-Fetch-Site") not in (None, "same-origin", "none"):
            raise StudioError(403, "the studio answers its own page only, not another site's")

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
        from bsr_gym.inputs import parse_json

        try:
            data = parse_json(request.get_data(cache=False), "the request body", max_bytes=MAX_BODY)
        except ValueError as error:
            raise StudioError(400, f"the request body must be JSON: {{\"{COMPOSITION_KEY}\": [\"rex-walk\", "
                                   f"\"rex-turn\", ...]}} ({error})") from None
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

    server = make_server(host, port, create_app(runs, allowed_hosts(host)), threaded=True)
    print(f"bsr-gym studio on http://{host}:{server.server_port}/ (Ctrl-C stops it)", flush=True)
    try:
        server.serve_forever()
    except KeyboardInterrupt:
        pass
    finally:
        server.server_close()
