"""A reference page per env id, written from the registry when the site is built.

Each registered ``BSR/*`` name (the versions of an id on one page) gets ``envs/<Name>.md``: its
versions, its spaces, what it is made with, its task's bars, the controllers that ship for it,
and its class's docstring (Gymnasium's sections: description, spaces, rewards, arguments,
version history). Nothing is written twice: every line comes from the code.
"""
from __future__ import annotations

import inspect
import re
import warnings
from collections import defaultdict
from pathlib import Path


def _pages() -> dict[str, list[str]]:
    """Unversioned name -> its registered ids, oldest version first."""
    import gymnasium as gym

    import bsr_gym  # noqa: F401  (registers the ids)

    names: dict[str, list[str]] = defaultdict(list)
    for env_id in sorted(gym.registry):
        if env_id.startswith("BSR/"):
            names[env_id.split("/", 1)[1].rsplit("-v", 1)[0]].append(env_id)
    return dict(names)


def _bars(env) -> list[str]:
    from bsr_gym.tasks import TASKS

    task = getattr(env.unwrapped, "task", None)
    entry = TASKS.get(getattr(task, "name", None))
    if entry is None:
        return []
    lines = [f"- paper: {bar.says}" for bar in entry.bars]
    return lines + [f"- robust (20 s, held-out pushes): {bar.says}" for bar in entry.robust_bars]


def _keyword_groups(env) -> list[str]:
    """An articulated env's keywords by typed group (``bsr_gym.envs.options``), as this id makes them."""
    options = getattr(getattr(env.unwrapped, "motion_env", env.unwrapped), "options", None)
    if options is None:
        return []
    lines = ["Keywords, by group (`bsr_gym.envs.options`), as this id makes them:", "", "| group | keywords |", "|---|---|"]
    for group in options.GROUPS:
        values = getattr(options, group)
        lines.append(f"| `{type(values).__name__}` | " + ", ".join(f"`{k}={v!r}`" for k, v in values.keywords().items()) + " |")
    return lines + [""]


def page(name: str, ids: list[str]) -> str:
    """The Markdown of one env's reference page."""
    import gymnasium as gym

    from bsr_gym import pretrained

    latest = ids[-1]
    spec = gym.spec(latest)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # an older version's own "out of date" note
        env = gym.make(latest)
    cls = type(env.unwrapped)
    shipped = [n for n in pretrained.names() if pretrained.load(n).env_id in ids]
    lines = [f"# {name}", "", f"Versions: {', '.join(f'`{i}`' for i in ids)}; "
             f"`gym.make(\"{latest}\")` makes `{cls.__module__}.{cls.__name__}`.", "",
             "| | |", "|---|---|",
             f"| action space | `{env.action_space}` |",
             f"| observation space | `{env.observation_space}` |",
             f"| made with | `{spec.kwargs}` |", "", *_keyword_groups(env)]
    bars = _bars(env)
    if bars:
        lines += ["Success bars (`bsr_gym.metrics.bars_of`):", "", *bars, ""]
    if shipped:
        lines += ["Shipped controllers (`bsr-gym replay NAME --pretrained`): "
                  + ", ".join(f"`{n}`" for n in shipped) + ".", ""]
    env.close()
    doc = re.sub(r":(?:class|mod|meth|func|attr):`~?([^`]+)`", r"`\1`", inspect.cleandoc(cls.__doc__ or ""))
    summary, _, sections = doc.partition("\n## ")
    lines += [summary, ""]
    if sections:
        # the docstring's sections, one level down; its reStructuredText literals as Markdown code
        lines += [("## " + sections).replace("## ", "### ").replace("``", "`"), ""]
    return "\n".join(lines)


def write(folder: Path) -> list[Path]:
    """Every env's page and an index into ``folder``; the paths written."""
    folder.mkdir(parents=True, exist_ok=True)
    pages = _pages()
    written = []
    for name, ids in pages.items():
        path = folder / f"{name}.md"
        path.write_text(page(name, ids))
        written.append(path)
    index = ["# Env reference", "", "One page per env, written from the registry when this site is built: "
             "the one-step envs (a whole controller per step), their per-step twins (`...Control`, "
             "for agents that act at every control step) and their policy-search envs (`...Policy`, "
             "a neural policy's weights per step).", "", "```{toctree}", ":maxdepth: 1", "",
             *sorted(pages), "```", ""]
    (folder / "index.md").write_text("\n".join(index))
    return written


def setup(app):
    app.connect("builder-inited", lambda app: write(Path(app.srcdir) / "reference"))
    return {"parallel_read_safe": True}
