"""The browser viewer and the studio: scenes read off the simulator, the HTML page, the studio's API,
and both driven end to end in headless Chromium (skipped, with the reason, where none is installed)."""
from __future__ import annotations

import base64
import io
import json
import shutil
import subprocess
import threading
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

from bsr_gym import pretrained
from bsr_gym.viewer import Segment, motion_scene, viewer_html, write_html

from . import cli_process
from bsr_gym.viewer.studio import Composer, Library, create_app, read_composition

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
REX_SEQUENCE = ["rex-walk", "rex-turn", "rex-walk-again"]


def shipped_segment(name: str) -> Segment:
    s = pretrained.load(name)
    return Segment(name, s.env_id, s.x, s.env_kwargs)


def cli(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    return cli_process.bsr_gym(*args, cwd=cwd, timeout=300)


# --- scenes: what the viewer shows is what was simulated -------------------------------------------------

@pytest.mark.parametrize("name", ["rex-walk", "bob-biped", "jello-jump", "a1-walk", "bob-biped-mujoco", "a1-walk-mujoco"])
def test_a_scene_scores_the_recorded_fitness_and_has_a_frame_every_thirtieth_of_a_second(name):
    shipped = pretrained.load(name)
    scene = motion_scene([shipped_segment(name)])
    segment = scene["segments"][0]
    assert segment["fitness"] == shipped.replay()[0]
    assert scene["frame_time"] == pytest.approx(1 / 30, rel=1e-9)
    assert len(scene["frames"]) == pytest.approx(segment["seconds"] * 30 + 1, abs=1)
    assert len(scene["com"]) == len(scene["frames"])
    json.dumps(scene, allow_nan=False)  # plain, finite JSON


def test_an_articulated_scene_is_the_simulators_state():
    """Every frame's link poses, put back on the figure, give the centre of mass the scene records,
    and the last frame's root is where the trajectory's last sample left it."""
    segment = shipped_segment("rex-walk")
    scene = motion_scene([segment])
    env = gym.make(segment.env_id, **segment.env_kwargs)
    env.reset(seed=0)
    env.step(segment.x)
    trajectory = env.unwrapped.last_trajectory
    root = scene["shapes"][0]["link"]
    last = np.array(scene["frames"][-1]).reshape(scene["n_links"], 7)[root]
    np.testing.assert_allclose(last[:3], trajectory.root_position[-1], atol=1e-4)
    link_masses = {}
    rods = env.unwrapped.character.rods
    for shape, rod in zip(scene["shapes"], rods):
        link_masses[shape["link"]] = rod.mass
    masses = np.array([link_masses[k] for k in range(scene["n_links"])])
    for k in (0, len(scene["frames"]) // 2, len(scene["frames"]) - 1):
        centres = np.array(scene["frames"][k]).reshape(-1, 7)[:, :3]  # rods' centre-of-mass frames
        np.testing.assert_allclose(masses @ centres / masses.sum(), scene["com"][k], atol=2e-4)
    assert scene["footfalls"] and all(f["time"] <= segment_seconds(scene) for f in scene["footfalls"])


def test_a_mujoco_scene_is_mujoco_s_motion():
    """On MuJoCo the scene is the poses MuJoCo recorded on PyBullet's figure of the same character:
    its last root where MuJoCo's trajectory left it, and the alternating forward footfalls the env
    counted off MuJoCo's own feet."""
    segment = shipped_segment("bob-biped-mujoco")
    scene = motion_scene([segment])
    env = gym.make(segment.env_id, **segment.env_kwargs)
    env.reset(seed=0)
    _, _, _, _, info = env.step(segment.x)
    trajectory = env.unwrapped.last_trajectory
    root = scene["shapes"][0]["link"]
    last = np.array(scene["frames"][-1]).reshape(scene["n_links"], 7)[root]
    np.testing.assert_allclose(last[:3], trajectory.root_position[-1], atol=1e-4)
    assert scene["segments"][0]["alternating_forward_footfalls"] == info["forward_steps"] == 9
    assert scene["segments"][0]["footfalls"] == len(scene["footfalls"])
    env.close()


def segment_seconds(scene) -> float:
    return sum(s["seconds"] for s in scene["segments"])


def test_a_sequence_plays_each_segment_after_the_one_before_as_compose_does():
    scene = motion_scene([shipped_segment(n) for n in REX_SEQUENCE], own_prelude=False)
    assert [s["fitness"] for s in scene["segments"]] == [pretrained.load(n).fitness for n in REX_SEQUENCE]
    starts = [s["first_frame"] for s in scene["segments"]]
    assert starts == sorted(starts) and starts[0] == 0
    assert scene["segments"][1]["start_time"] == pytest.approx(scene["segments"][0]["seconds"])
    # the second segment starts where the first ended
    first_end, second_start = scene["frames"][starts[1] - 1], scene["frames"][starts[1]]
    np.testing.assert_allclose(first_end, second_start, atol=1e-3)


@pytest.mark.parametrize("segments, says", [
    ([], "at least one controller"),
    (["jello-jump", "jello-tumble"], "plays one controller"),
])
def test_a_scene_that_cannot_be_made_says_why(segments, says):
    with pytest.raises(ValueError, match=says):
        motion_scene([shipped_segment(n) for n in segments])


def test_a_scene_of_scenarios_is_refused():
    s = shipped_segment("rex-walk")
    with pytest.raises(ValueError, match="one motion"):
        motion_scene([Segment("x", s.env_id, s.x, {"scenarios": [{"horizon": 1.0}]})])


def test_the_page_is_self_contained(tmp_path):
    scene = motion_scene([shipped_segment("jello-jump")])
    page = viewer_html({**scene, "title": "</script><b>x</b>"})
    assert "http://" not in page.replace("http://www.w3.org", "") and "https://" not in page
    assert "<script src" not in page and "BSRThree" in page and "</script><b>" not in page
    path = write_html(scene, tmp_path / "m.html")
    assert path.read_text() == viewer_html(scene)
    with pytest.raises(ValueError, match=".html"):
        write_html(scene, tmp_path / "m.gif")


# --- the command line -------------------------------------------------------------------------------------

def test_replay_and_compose_write_pages_and_refuse_bad_input_in_one_line(tmp_path):
    done = cli("replay", "jello-jump", "--html", "jump.html", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert (tmp_path / "jump.html").is_file() and not (tmp_path / "motion.gif").exists()
    (tmp_path / "walk.json").write_text(json.dumps({"composition": REX_SEQUENCE}))
    done = cli("compose", "--composition", "walk.json", "--html", "walk.html", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    printed = [float(line.rsplit(" ", 1)[1]) for line in done.stdout.splitlines() if "fitness" in line]
    assert printed == pytest.approx([pretrained.load(n).fitness for n in REX_SEQUENCE], abs=1e-6)
    (tmp_path / "broken.json").write_text("{")
    (tmp_path / "unknown.json").write_text(json.dumps({"composition": ["rex-walk", "rex-dance"]}))
    (tmp_path / "wrong.json").write_text(json.dumps({"segments": ["rex-walk"]}))
    for args, says in [(("replay", "jello-jump", "--html", "jump.html"), "exists"),
                       (("replay", "jello-jump", "--html", "jump.png"), ".html"),
                       (("compose", "--composition", "broken.json"), "not JSON"),
                       (("compose", "--composition", "unknown.json"), "rex-dance"),
                       (("compose", "--composition", "wrong.json"), '{"composition"'),
                       (("compose", "--composition", "missing.json"), "missing.json"),
                       (("compose", "rex-walk", "--composition", "walk.json"), "one of the two"),
                       (("compose", "rex-walk", "bob-biped", "--html", "x.html"), "one figure"),
                       (("studio", "--runs", "nowhere"), "not a folder")]:
        done = cli(*args, cwd=tmp_path)
        assert done.returncode == 2 and says in done.stderr and len(done.stderr.strip().splitlines()) == 1, (args, done)


def test_the_studio_listens_on_this_machine_only_unless_told_and_refuses_a_taken_port(tmp_path):
    import socket

    from bsr_gym.cli import build_parser

    assert build_parser().parse_args(["studio"]).host == "127.0.0.1"
    with socket.create_server(("127.0.0.1", 0)) as taken:
        done = cli("studio", "--port", str(taken.getsockname()[1]), cwd=tmp_path)
    assert done.returncode == 2 and "cannot listen" in done.stderr and len(done.stderr.strip().splitlines()) == 1


def test_read_composition_names_the_expected_form():
    assert read_composition({"composition": ["a", "b"]}) == ["a", "b"]
    for bad in ([], {"composition": []}, {"composition": "rex-walk"}, {"composition": [1]}, None,
                {"composition": ["a"] * 40}):
        with pytest.raises(ValueError, match="composition"):
            read_composition(bad)


# --- the studio's API --------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """A folder with one finished run (a short Rex walk) and one folder that is no run."""
    from bsr_gym import optimizers

    folder = tmp_path_factory.mktemp("runs")
    optimizers.optimize("BSR/RexWalk-v0", "random", budget=4, seed=0, workers=1, out=folder / "walk")
    (folder / "not-a-run").mkdir()
    return folder


@pytest.fixture(scope="module")
def client(runs):
    return create_app(runs).test_client()


def test_the_studio_lists_shipped_controllers_and_run_folders(client):
    listed = {c["name"]: c for c in client.get("/api/controllers").json["controllers"]}
    assert set(pretrained.names()) <= set(listed)
    assert listed["runs/walk"] == {"name": "runs/walk", "source": "run", "env_id": "BSR/RexWalk-v0",
                                   "character": "rex", "controller": "time", "articulated": True}
    assert "runs/not-a-run" not in listed and listed["rex-walk"]["source"] == "shipped"


def test_the_studio_composes_as_compose_does_and_simulates_each_prefix_once(runs):
    composer = Composer(Library(runs))
    scene = composer.compose(REX_SEQUENCE)
    expected = motion_scene([shipped_segment(n) for n in REX_SEQUENCE], own_prelude=False)
    assert scene["frames"] == expected["frames"] and scene["timing"]["simulated"] == 3
    assert [s["fitness"] for s in scene["segments"]] == [s["fitness"] for s in expected["segments"]]
    assert composer.compose(REX_SEQUENCE)["timing"]["simulated"] == 0
    longer = composer.compose([*REX_SEQUENCE, "runs/walk"])
    assert longer["timing"]["simulated"] == 1 and longer["frames"][: len(scene["frames"])] == scene["frames"]


@pytest.mark.parametrize("body, status, says", [
    ({"composition": ["rex-walk", "rex-dance"]}, 404, "rex-dance"),
    ({"composition": ["runs/../walk"]}, 404, "unknown controller"),
    ({"composition": ["runs/not-a-run"]}, 404, "unknown controller"),
    ({"composition": ["rex-walk", "bob-biped"]}, 422, "one figure"),
    ({"composition": ["rex-walk", "jello-jump"]}, 422, "mass-spring"),
    ({"composition": []}, 400, "a composition is"),
    ({"segments": ["rex-walk"]}, 400, "a composition is"),
    ("{not json", 400, "must be JSON"),
])
def test_the_studio_refuses_bad_requests_with_a_4xx_and_a_message(client, body, status, says):
    data = body if isinstance(body, str) else json.dumps(body)
    response = client.post("/api/compose", data=data, content_type="application/json")
    assert response.status_code == status and says in response.json["error"]


def test_the_studio_serves_only_its_own_files(client):
    assert client.get("/").status_code == 200
    assert client.get("/static/studio.js").status_code == 200
    assert client.get("/static/../pyproject.toml").status_code == 404
    assert client.get("/static/secret.js").status_code == 404
    assert client.get("/api/compose").status_code == 405
    assert "error" in client.get("/nowhere").json


# --- in a real browser -------------------------------------------------------------------------------------

# software WebGL for our own pages, asked for by name (Chromium deprecated falling back to it silently)
BROWSER_ARGS = ["--no-sandbox", "--disable-gpu", "--enable-unsafe-swiftshader", "--disable-background-networking",
                "--disable-component-update", "--disable-sync", "--no-first-run"]


@pytest.fixture(scope="module")
def browser():
    if CHROMIUM is None:
        pytest.skip("no Chromium here (Debian: apt-get install chromium); .ci/run installs it where it can")
    sync_api = pytest.importorskip("playwright.sync_api", reason="playwright (the test extra) is not installed")
    with sync_api.sync_playwright() as pw:
        launched = pw.chromium.launch(executable_path=CHROMIUM, args=BROWSER_ARGS)
        yield launched
        launched.close()


@pytest.fixture()
def page(browser):
    opened = browser.new_page(viewport={"width": 1100, "height": 700}, accept_downloads=True)
    opened.errors = []
    opened.on("pageerror", lambda error: opened.errors.append(str(error)))
    yield opened
    opened.close()


def canvas_pixels(page) -> np.ndarray:
    import imageio.v3 as iio

    url = page.evaluate("document.querySelector('.bsr-stage canvas').toDataURL('image/png')")
    return iio.imread(io.BytesIO(base64.b64decode(url.split(",", 1)[1])))


def test_the_viewer_draws_plays_and_scrubs_in_a_browser(page, tmp_path):
    path = write_html(motion_scene([shipped_segment("rex-walk")]), tmp_path / "rex.html")
    page.goto(path.as_uri())
    page.wait_for_function("window.bsrViewer && window.bsrViewer.ready")
    page.wait_for_timeout(200)
    start = canvas_pixels(page)
    assert start[..., :3].std() > 5 and len(np.unique(start[..., :3].reshape(-1, 3), axis=0)) > 50  # not blank
    page.fill(".bsr-scrub", "100")  # scrubbing moves to that frame
    page.wait_for_timeout(200)
    assert page.evaluate("window.bsrViewer.frame") == 100 and page.inner_text(".bsr-clock") == "3.33 s"
    assert np.abs(canvas_pixels(page).astype(int) - start.astype(int)).sum() > 1000
    page.fill(".bsr-scrub", "0")
    page.select_option(".bsr-speed", "4")
    page.click(".bsr-play")
    page.wait_for_function("window.bsrViewer.frame > 30")
    assert page.errors == []


def test_the_first_view_shows_every_mass_of_mr_jello(page, tmp_path):
    """The camera frames the whole figure, from the ground up: every mass projects inside the canvas."""
    path = write_html(motion_scene([shipped_segment("jello-jump")]), tmp_path / "jump.html")
    page.goto(path.as_uri())
    page.wait_for_function("window.bsrViewer && window.bsrViewer.ready")
    corners = page.evaluate("""() => {
        const viewer = window.bsrViewer;
        viewer.camera.updateMatrixWorld();
        return viewer.bodies.masses.map((m) => m.position.clone().project(viewer.camera)).map((p) => [p.x, p.y]);
    }""")
    assert len(corners) == 8 and all(abs(x) < 0.95 and abs(y) < 0.95 for x, y in corners), corners


@pytest.fixture(scope="module")
def studio_url(runs):
    import logging

    from werkzeug.serving import make_server

    logging.getLogger("werkzeug").setLevel(logging.ERROR)  # no line per request in the test log

    server = make_server("127.0.0.1", 0, create_app(runs), threaded=True)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    yield f"http://127.0.0.1:{server.server_port}/"
    server.shutdown()


def test_a_composition_built_by_clicks_plays_and_matches_compose(page, studio_url, tmp_path):
    page.goto(studio_url)
    page.wait_for_function("window.bsrStudio && window.bsrStudio.ready")
    page.select_option("#character", "rex")
    for name in REX_SEQUENCE:
        page.click(f"#library li[data-name='{name}'] button.add")
    assert page.locator("#timeline li").count() == 3
    page.click("#compose")
    page.wait_for_function("window.bsrViewer.ready && window.bsrStudio.lastScene")
    page.wait_for_function("window.bsrViewer.frame > 0")  # it plays
    fitness = page.evaluate("window.bsrStudio.lastScene.segments.map(s => s.fitness)")
    with page.expect_download() as download:
        page.click("#save")
    saved = tmp_path / "composition.json"
    download.value.save_as(saved)
    assert json.loads(saved.read_text()) == {"composition": REX_SEQUENCE}
    done = cli("compose", "--composition", str(saved), "--html", str(tmp_path / "c.html"), cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    printed = [float(line.rsplit(" ", 1)[1]) for line in done.stdout.splitlines() if "fitness" in line]
    assert printed == pytest.approx(fitness, abs=1e-6)
    assert canvas_pixels(page)[..., :3].std() > 5
    # the same composition again comes from the cache
    page.click("#compose")
    page.wait_for_function("window.bsrStudio.lastScene.timing.simulated === 0")  # (its time: benchmarks/bench_studio.py)
    assert page.errors == []


def test_the_studio_page_shows_a_refusal(page, studio_url):
    page.goto(studio_url)
    page.wait_for_function("window.bsrStudio && window.bsrStudio.ready")
    page.click("#library li[data-name='rex-walk'] button.add")
    page.select_option("#character", "bob")
    page.click("#library li[data-name='bob-biped'] button.add")
    page.click("#compose")
    page.wait_for_function("document.getElementById('error').textContent.length > 0")
    assert "one figure" in page.inner_text("#error")
    page.click("#clear")
    page.click("#compose")
    assert "empty" in page.inner_text("#error")
