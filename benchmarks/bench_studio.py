"""How long the studio takes from a click to a composition playing, measured in headless Chromium.

    python benchmarks/bench_studio.py [--repeats 5] [--cases first again extended]

A studio server on localhost (a thread of this process) and Debian's Chromium driven by
Playwright. Each measurement is from the click on "Simulate and play" to the viewer having the
new scene loaded and drawn (``bsrStudio.lastSeconds``: the request, the simulation if any, the
JSON, building the figure). Cases, interleaved in each repeat with a fresh server each time:
- first: Rex's walk, turn, walk composed for the first time (three segments simulated);
- again: the same composition chosen again (all three from the cache);
- extended: walk, turn seen before, then walk, turn, walk (one new segment simulated).
The bar: under a second after the first simulation of each segment (the last two cases).
``--cases`` measures some of them only ("extended" alone both simulates and reads the cache).
"""
from __future__ import annotations

import logging
import shutil
import statistics
import threading

from playwright.sync_api import sync_playwright
from werkzeug.serving import make_server

from bsr_gym.viewer.studio import create_app
from bsr_gym.cli.common import OneLineParser

# software WebGL for our own pages, asked for by name (Chromium deprecated falling back to it silently)
ARGS = ["--no-sandbox", "--disable-gpu", "--enable-unsafe-swiftshader", "--disable-background-networking",
        "--disable-component-update", "--disable-sync", "--no-first-run"]
SEQUENCE = ["rex-walk", "rex-turn", "rex-walk-again"]
CASES = ("first", "again", "extended")


def play(page, names: list[str]) -> tuple[float, int]:
    page.click("#clear")
    for name in names:
        page.click(f"#library li[data-name='{name}'] button.add")
    page.evaluate("window.bsrStudio.lastScene = null")
    page.click("#compose")
    page.wait_for_function("window.bsrStudio.lastScene && !window.bsrStudio.busy")
    return page.evaluate("window.bsrStudio.lastSeconds"), page.evaluate("window.bsrStudio.lastScene.timing.simulated")


def main() -> None:
    parser = OneLineParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--cases", nargs="+", choices=CASES, default=list(CASES), help="which cases to measure")
    args = parser.parse_args()
    if args.repeats < 1:
        parser.error("--repeats is at least 1")
    logging.getLogger("werkzeug").setLevel(logging.ERROR)  # no line per request
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    if chromium is None:
        raise SystemExit("needs Chromium (Debian: apt-get install chromium)")
    times: dict[str, list[float]] = {case: [] for case in CASES if case in args.cases}
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=chromium, args=ARGS)
        for _ in range(args.repeats):
            for case in times:
                server = make_server("127.0.0.1", 0, create_app(None), threaded=True)
                threading.Thread(target=server.serve_forever, daemon=True).start()
                page = browser.new_page(viewport={"width": 1100, "height": 700})
                page.goto(f"http://127.0.0.1:{server.server_port}/")
                page.wait_for_function("window.bsrStudio && window.bsrStudio.ready")
                page.select_option("#character", "rex")
                if case == "again":
                    play(page, SEQUENCE)
                elif case == "extended":
                    play(page, SEQUENCE[:2])
                seconds, simulated = play(page, SEQUENCE)
                times[case].append(seconds)
                page.close()
                server.shutdown()
        browser.close()
    print(f"click to playing, Rex walk + turn + walk, {args.repeats} repeats (median, min-max):")
    for case, values in times.items():
        print(f"  {case:9s} {statistics.median(values):6.3f} s  ({min(values):.3f}-{max(values):.3f})")
    if "first" in times and "again" in times:
        print(f"  ratio first / again: {statistics.median(times['first']) / statistics.median(times['again']):.1f}x")


if __name__ == "__main__":
    main()
