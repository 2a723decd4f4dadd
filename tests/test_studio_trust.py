"""The studio answers its own page only, bounds what one client can take, and lists broken folders."""
from __future__ import annotations

import json
import threading
import time

import pytest

pytest.importorskip("flask", reason="the studio extra (flask) is not installed")
pytest.importorskip("pybullet", reason="the studio reads motions off PyBullet")

from bsr_gym.viewer import studio  # noqa: E402
from bsr_gym.viewer.studio import Composer, Library, allowed_hosts, create_app  # noqa: E402
from tests.test_viewer import browser, page  # noqa: E402,F401  (the browser fixtures)

COMPOSE = {"composition": ["rex-walk"]}


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """One playable run, and folders that cannot be played, each in its own way."""
    from bsr_gym import optimizers

    folder = tmp_path_factory.mktemp("runs")
    optimizers.optimize("BSR/RexWalk-v0", "random", budget=2, seed=0, workers=1, out=folder / "walk",
                        env_kwargs={"n_steps": 60})
    outside = tmp_path_factory.mktemp("elsewhere")
    optimizers.optimize("BSR/RexWalk-v0", "random", budget=2, seed=0, workers=1, out=outside / "secret",
                        env_kwargs={"n_steps": 60})
    (folder / "linked").symlink_to(outside / "secret")
    for name, change in (("unknown-env", {"env_id": "BSR/Nothing-v0"}), ("window", {"env_kwargs": {"gui": True}})):
        copy = folder / name
        copy.mkdir()
        for file in ("best.json", "history.csv"):
            (copy / file).write_bytes((folder / "walk" / file).read_bytes())
        config = json.loads((folder / "walk" / "config.json").read_text())
        (copy / "config.json").write_text(json.dumps({**config, **change}))
    (folder / "garbled").mkdir()
    (folder / "garbled" / "config.json").write_bytes(b"\xff\xfe{")
    return folder


@pytest.fixture(scope="module")
def client(runs):
    return create_app(runs).test_client()


def test_every_folder_that_cannot_be_played_is_listed_with_its_reason(client):
    response = client.get("/api/controllers")
    assert response.status_code == 200
    listed = {c["name"]: c for c in response.json["controllers"]}
    assert "unplayable" not in listed["runs/walk"]
    reasons = {name: listed[f"runs/{name}"]["unplayable"] for name in ("unknown-env", "window", "garbled", "linked")}
    assert "'BSR/Nothing-v0' is not a bsr-gym env" in reasons["unknown-env"]
    assert "'gui' cannot come from a file" in reasons["window"]
    assert "not UTF-8" in reasons["garbled"] or "not a readable" in reasons["garbled"]
    assert "symbolic link" in reasons["linked"]
    for name in reasons:
        response = client.post("/api/compose", json={"composition": [f"runs/{name}"]})
        assert response.status_code in (404, 422) and response.json["error"], name


@pytest.mark.parametrize("headers, status", [
    ({"Host": "localhost:8765"}, 200),
    ({"Host": "127.0.0.1:8765", "Origin": "http://127.0.0.1:8765", "Sec-Fetch-Site": "same-origin"}, 200),
    ({"Host": "attacker.example:8765"}, 403),  # DNS rebinding: another name for this machine
    ({"Host": "localhost:8765", "Origin": "http://attacker.example"}, 403),
    ({"Host": "localhost:8765", "Origin": "http://localhost:9999"}, 403),  # another local server's page
    ({"Host": "localhost:8765", "Origin": "null"}, 403),
    ({"Host": "localhost:8765", "Sec-Fetch-Site": "cross-site"}, 403),
])
def test_a_request_that_names_another_host_or_site_is_refused(client, headers, status):
    response = client.get("/api/controllers", headers=headers)
    assert response.status_code == status, response.json
    composed = client.post("/api/compose", data=json.dumps(COMPOSE), content_type="application/json", headers=headers)
    assert composed.status_code == status
    if status == 403:
        assert "own page" in composed.json["error"] or "answers requests to" in composed.json["error"]


def test_the_hosts_allowed_follow_the_address_it_listens_on():
    assert allowed_hosts("127.0.0.1") == ("127.0.0.1", "localhost", "::1")
    assert allowed_hosts("0.0.0.0") == ("127.0.0.1", "localhost", "::1")
    assert allowed_hosts("192.0.2.7")[-1] == "192.0.2.7"
    response = create_app(None, hosts=allowed_hosts("192.0.2.7")).test_client().get("/", headers={"Host": "192.0.2.7"})
    assert response.status_code == 200


@pytest.mark.parametrize("body, status, says", [
    (b"x" * (studio.MAX_BODY + 1), 413, "413"),
    (b"[" * 100_000 + b"]" * 100_000, 413, "413"),
    (b"[" * 5_000 + b"]" * 5_000, 400, "nested more than 64 deep"),
    (b'{"composition": "\xff"}', 400, "not UTF-8"),
    (b"", 400, "must be JSON"),
])
def test_bodies_too_large_or_too_deep_are_refused(client, body, status, says):
    response = client.post("/api/compose", data=body, content_type="application/json")
    assert response.status_code == status and says in response.json["error"]


def test_the_cache_keeps_the_most_recently_used_segments(monkeypatch, runs):
    monkeypatch.setattr(studio, "MAX_CACHED", 2)
    monkeypatch.setattr(studio, "articulated_play", lambda segment, prelude: {"segment": {"label": segment.label}})
    monkeypatch.setattr(studio, "assemble", lambda plays, title: {"title": title})
    composer = Composer(Library(runs))
    assert composer.compose(["rex-walk", "rex-turn"])["timing"]["simulated"] == 2
    assert composer.compose(["rex-walk", "rex-turn", "rex-walk-again"])["timing"]["simulated"] == 1
    assert [len(key) for key in composer._plays] == [2, 3]  # the least recently used prefix (rex-walk alone) dropped
    assert composer.compose(["rex-walk"])["timing"]["simulated"] == 1
    assert [len(key) for key in composer._plays] == [3, 1]


def test_a_client_cannot_starve_the_others(monkeypatch, runs):
    """One simulates, one waits; a third is answered 503 at once, and a waiter is answered 503 after max_wait."""
    started, release = threading.Event(), threading.Event()

    def slow(segment, prelude):
        started.set()
        release.wait(10)
        return {"segment": {"label": segment.label}}

    monkeypatch.setattr(studio, "articulated_play", slow)
    monkeypatch.setattr(studio, "assemble", lambda plays, title: {"title": title})
    client = create_app(runs, max_waiting=1, max_wait=0.5).test_client()
    results = {}

    def post(key, names):
        results[key] = client.post("/api/compose", json={"composition": names})

    first = threading.Thread(target=post, args=("first", ["rex-walk"]))
    first.start()
    assert started.wait(10)
    waiting = threading.Thread(target=post, args=("waiting", ["rex-turn"]))
    waiting.start()
    time.sleep(0.1)
    refused = client.post("/api/compose", json={"composition": ["rex-walk-again"]})
    assert refused.status_code == 503 and "busy" in refused.json["error"]
    waiting.join(5)
    assert results["waiting"].status_code == 503  # its turn did not come within max_wait
    assert client.get("/api/controllers").status_code == 200  # listing is never blocked by a simulation
    release.set()
    first.join(10)
    assert results["first"].status_code == 200


def test_another_sites_page_in_a_browser_cannot_drive_the_studio(page, runs):  # noqa: F811
    """A page served by another local server posts to the studio as a web page can (no-cors): refused."""
    import http.server
    import logging

    from werkzeug.serving import make_server

    logging.getLogger("werkzeug").setLevel(logging.ERROR)
    app = create_app(runs)
    composer = app.config["composer"]
    calls = []
    composer.compose = lambda names: calls.append(names) or {"title": "x"}
    server = make_server("127.0.0.1", 0, app, threaded=True)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    target = f"http://127.0.0.1:{server.server_port}/api/compose"

    class Attacker(http.server.BaseHTTPRequestHandler):
        def do_GET(self):
            body = (f"<script>fetch({json.dumps(target)}, {{method: 'POST', mode: 'no-cors', "
                    f"body: JSON.stringify({json.dumps(COMPOSE)}), headers: {{'Content-Type': 'text/plain'}}}})"
                    ".then(() => document.title = 'sent', () => document.title = 'sent');</script>").encode()
            self.send_response(200)
            self.send_header("Content-Type", "text/html")
            self.end_headers()
            self.wfile.write(body)

        def log_message(self, *args):
            pass

    attacker = http.server.ThreadingHTTPServer(("127.0.0.1", 0), Attacker)
    threading.Thread(target=attacker.serve_forever, daemon=True).start()
    try:
        page.goto(f"http://localhost:{attacker.server_port}/")
        page.wait_for_function("document.title === 'sent'")
        assert calls == []
        page.goto(f"http://127.0.0.1:{server.server_port}/")  # the studio's own page still works
        page.wait_for_function("window.bsrStudio && window.bsrStudio.ready")
        assert page.locator("#library li.unplayable").count() >= 4
    finally:
        attacker.shutdown()
        server.shutdown()
