"""Generate the pages that come from the code: one page per registered env id, the
command-line reference and the API reference (run by ``conf.py`` at every build).

An env page is made from the registry's spec and the docstrings, as Gymnasium's
``gen_mds.py`` does, so a newly registered id gets its page without any edit here.
``python docs/gen_env_pages.py`` writes the pages without building the site.
"""

from __future__ import annotations

import importlib
import inspect
import pkgutil
import re
import sys
from pathlib import Path

DOCS = Path(__file__).resolve().parent
ROOT = DOCS.parent

#: generated files (ignored by git: docs/.gitignore)
ENV_DIR = "envs"
CLI_PAGE = "cli.md"
API_DIR = "api"

#: packages whose public modules the API reference documents (a name starting with an
#: underscore is private and skipped, as are the command-line programs: the CLI page)
API_PACKAGES = ("drill_env", "agents")
API_SKIP = ("agents.cli",)

#: the main rig's id, whose page also carries the notes moved out of the env's docstring
MAIN_ID = "DrillString-v0"
MOVED_ENV_NOTES = "_moved/env_docstring.md"

_ROLE = re.compile(r"(?<![`\w]):(\w+(?::\w+)?):`")


def env_ids() -> list[str]:
    """The registered ids of drill_env (every id whose entry point lives in drill_env)."""
    import gymnasium as gym

    import drill_env  # noqa: F401  (registers the ids)

    return [k for k, spec in gym.registry.items()
            if str(spec.entry_point).startswith("drill_env.")]


def page_name(env_id: str) -> str:
    """The page (without suffix) of ``env_id`` under ``docs/envs/``."""
    return env_id


def _myst(text: str) -> str:
    """A Markdown docstring with reST roles (``:class:`x```) turned into MyST's (``{class}`x```)."""
    return _ROLE.sub(lambda m: "{" + m.group(1).replace("py:", "") + "}`", text)


def _demote(text: str, levels: int = 1) -> str:
    """Markdown headings one level down (the page's title is the only ``#``)."""
    return re.sub(r"^(#+) ", lambda m: "#" * (len(m.group(1)) + levels) + " ", text,
                  flags=re.M)


def _under(text: str, top: int) -> str:
    """Markdown headings shifted so that the highest one is at level ``top``."""
    levels = [len(m) for m in re.findall(r"^(#+) ", text, flags=re.M)]
    return _demote(text, top - min(levels)) if levels and min(levels) < top else text


def _rst_block(text: str) -> str:
    """A reST docstring embedded in a MyST page."""
    return "```{eval-rst}\n" + text.strip() + "\n```\n"


def _docstring_block(obj) -> str:
    doc = inspect.getdoc(obj) or ""
    if re.search(r"^## ", doc, flags=re.M):  # Markdown (Gymnasium-style env docstring)
        return _demote(_myst(doc)) + "\n"
    return _rst_block(doc)


def env_page(env_id: str) -> str:
    """The MyST text of the page of ``env_id``."""
    import gymnasium as gym

    spec = gym.spec(env_id)
    kwargs = dict(spec.kwargs)
    env = gym.make(env_id)
    try:
        core = env.unwrapped
        action_space, obs_space = env.action_space, env.observation_space
        obs_names = list(getattr(core, "obs_names", []) or [])
    finally:
        env.close()
    model_key = kwargs.get("model")
    lines = [f"# `{env_id}`", ""]
    if model_key:
        from drill_env.models import MODELS

        mod = importlib.import_module(MODELS[model_key].split(":")[0])
        summary = (inspect.getdoc(mod) or "").split("\n\n")[0]
        lines += [summary.replace("\n", " "), ""]
    lines += ["| | |", "|---|---|",
              f"| Action space | `{action_space}` |",
              f"| Observation space | `Box{tuple(obs_space.shape)}`, "
              f"`{obs_space.dtype}` |",
              f"| Observation entries | {', '.join(f'`{n}`' for n in obs_names) or '-'} |",
              f"| Episode length | {spec.max_episode_steps} control steps |",
              f"| Entry point | `{spec.entry_point}` |",
              f"| Vector entry point | `{spec.vector_entry_point}` |",
              f"| Keyword arguments | {', '.join(f'`{k}={v!r}`' for k, v in kwargs.items()) or 'none'} |",
              "",
              "```python",
              "import gymnasium as gym",
              "import drill_env  # registers the ids",
              "",
              f'env = gym.make("{env_id}")',
              f'vec = gym.make_vec("{env_id}", num_envs=8, '
              'vectorization_mode="vector_entry_point")',
              "```", ""]
    if model_key:
        lines += ["## The environment", "",
                  "The environment layer is the same for every id; its contract "
                  "(spaces, reward, episode end, arguments) is on the page of "
                  "{doc}`DrillString-v0`. The model's task (its inputs, observation "
                  "and reward) is {class}`drill_env.models.task.ModelCore`. The model's "
                  f"equations and parameters: {{mod}}`{mod.__name__}` and {{doc}}`/variants`.", ""]
    else:
        from drill_env.envs.drill_string import DrillStringEnv

        lines += [_docstring_block(DrillStringEnv)]
        moved = DOCS / MOVED_ENV_NOTES
        if env_id == MAIN_ID and moved.exists():  # the env docstring's former paragraphs
            lines += ["## Notes", "", _under(_myst(moved.read_text()), 3), ""]
    lines += ["", "```{note}", "This page is generated from the registry and the docstrings "
              "by `docs/gen_env_pages.py`; edit the docstrings, not the page.", "```", ""]
    return "\n".join(lines)


def env_index(ids: list[str]) -> str:
    import gymnasium as gym

    rows = ["# Environments", "",
            "Every registered id, with a page generated from its spec and docstrings. "
            "All of them share one environment layer, "
            "{class}`drill_env.envs.drill_string.DrillStringEnv`, and have the native "
            "vector env (`gym.make_vec(id, num_envs=N, "
            'vectorization_mode="vector_entry_point")`).', "",
            "| id | keyword arguments | steps |", "|---|---|---:|"]
    for k in ids:
        spec = gym.spec(k)
        kw = ", ".join(f"`{a}={v!r}`" for a, v in spec.kwargs.items()) or "-"
        rows.append(f"| [`{k}`]({page_name(k)}.md) | {kw} | {spec.max_episode_steps} |")
    rows += ["", "```{toctree}", ":hidden:", "", *[page_name(k) for k in ids], "```", ""]
    return "\n".join(rows)


def cli_modules() -> list[str]:
    """The modules of ``agents.cli`` that define a command (a ``build_parser`` function)."""
    import agents.cli

    names = []
    for info in sorted(pkgutil.iter_modules(agents.cli.__path__), key=lambda i: i.name):
        mod = importlib.import_module(f"agents.cli.{info.name}")
        if callable(getattr(mod, "build_parser", None)):
            names.append(info.name)
    return names


def cli_page() -> str:
    lines = ["# Command-line reference", "",
             "Every command is installed as `drill-env-<name>` (underscores as hyphens) and "
             "runs as `python scripts/<name>.py` too. Invalid arguments exit with status 2 "
             "and a one-line message. This page is generated from the parsers "
             "(`agents.cli.<name>.build_parser`).", ""]
    for name in cli_modules():
        mod = importlib.import_module(f"agents.cli.{name}")
        summary = (inspect.getdoc(mod) or "").split("\n\n")[0].replace("\n", " ")
        cmd = "drill-env-" + name.replace("_", "-")
        lines += [f"## `{cmd}`", "", summary, "",
                  "```{eval-rst}", ".. argparse::", f"   :module: agents.cli.{name}",
                  "   :func: build_parser", f"   :prog: {cmd}", "   :nodescription:",
                  "```", ""]
    return "\n".join(lines)


def api_modules() -> list[str]:
    """The public modules of :data:`API_PACKAGES` (no part of the name private)."""
    out = []
    for pkg_name in API_PACKAGES:
        pkg = importlib.import_module(pkg_name)
        out.append(pkg_name)
        for info in pkgutil.walk_packages(pkg.__path__, prefix=pkg_name + "."):
            name = info.name
            if any(part.startswith("_") for part in name.split(".")):
                continue
            if name.startswith(API_SKIP):
                continue
            out.append(name)
    return sorted(out)


def api_pages() -> dict[str, str]:
    pages = {}
    mods = api_modules()
    for name in mods:
        title = f"``{name}``"
        pages[f"{name}.rst"] = "\n".join([
            title, "=" * len(title), "", f".. automodule:: {name}", ""])
    index = ["# API reference", "",
             "The public modules (generated: one page per module, from its docstrings).", ""]
    for top in API_PACKAGES:
        index += [f"## `{top}`", "", "```{toctree}", ":maxdepth: 1", "",
                  *[m for m in mods if m == top or m.startswith(top + ".")], "```", ""]
    pages["index.md"] = "\n".join(index)
    return pages


def _write(path: Path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    if not path.exists() or path.read_text() != text:  # unchanged pages stay unchanged
        path.write_text(text)


def write_all(docs: Path = DOCS) -> list[Path]:
    """Write every generated page under ``docs``; return their paths."""
    if str(ROOT) not in sys.path:
        sys.path.insert(0, str(ROOT))
    written = []
    ids = env_ids()
    env_dir = docs / ENV_DIR
    keep = {f"{page_name(k)}.md" for k in ids} | {"index.md"}
    for old in env_dir.glob("*.md"):
        if old.name not in keep:  # an id no longer registered
            old.unlink()
    for k in ids:
        _write(env_dir / f"{page_name(k)}.md", env_page(k))
        written.append(env_dir / f"{page_name(k)}.md")
    _write(env_dir / "index.md", env_index(ids))
    _write(docs / CLI_PAGE, cli_page())
    keep_api = set(api_pages())
    for old in (docs / API_DIR).glob("*.*"):
        if old.name not in keep_api:
            old.unlink()
    for rel, text in api_pages().items():
        _write(docs / API_DIR / rel, text)
        written.append(docs / API_DIR / rel)
    return written


if __name__ == "__main__":
    for p in write_all():
        print(p.relative_to(ROOT))
