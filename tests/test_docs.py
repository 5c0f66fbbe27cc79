"""The examples in the docstrings and the README run as written."""

import doctest
import re
from pathlib import Path

import pytest

import drill_env.sim.options
import drill_env.sim.params
import drill_env.sim.simulator

ROOT = Path(__file__).resolve().parent.parent


@pytest.mark.parametrize("module", [drill_env.sim.options, drill_env.sim.params,
                                    drill_env.sim.simulator])
def test_module_docstring_examples(module):
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS)
    assert result.attempted > 0 and result.failed == 0


def test_readme_python_blocks_run():
    blocks = re.findall(r"```python\n(.*?)```", (ROOT / "README.md").read_text(), re.S)
    assert len(blocks) >= 2
    for code in blocks:
        exec(compile(code, "README.md", "exec"), {})


# --- the documentation site (docs/) -------------------------------------------------------

def _gen_env_pages():
    import importlib.util

    spec = importlib.util.spec_from_file_location("gen_env_pages",
                                                  ROOT / "docs" / "gen_env_pages.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_docs_build_command_exists():
    """One command builds the site with warnings as errors and runs its tutorials; the
    ``docs`` extra installs what it needs; CI runs it."""
    import tomllib

    build = ROOT / "docs" / "build.sh"
    text = build.read_text()
    assert build.stat().st_mode & 0o111, "docs/build.sh is not executable"
    assert re.search(r"sphinx -W .*-b html", text) and re.search(r"sphinx -W .*-b doctest", text)
    extras = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"][
        "optional-dependencies"]
    names = {re.split(r"[<>=\[ ]", d)[0].lower() for d in extras["docs"]}
    assert {"sphinx", "myst-parser", "numpydoc", "sphinx-argparse", "furo"} <= names
    assert 'pip install -e ".[docs]" && bash docs/build.sh' in (ROOT / ".ci" / "run").read_text()
    conf = (ROOT / "docs" / "conf.py").read_text()
    assert "sphinx.ext.intersphinx" not in conf  # the build needs no network


def test_env_pages_cover_every_registered_id():
    """docs/gen_env_pages.py makes a page for every registered id, read from the registry:
    an id registered later gets its page without an edit to the generator."""
    import gymnasium as gym

    import drill_env  # noqa: F401

    gen = _gen_env_pages()
    registered = [k for k in gym.registry if k.startswith("DrillString")]
    assert len(registered) >= 7 and gen.env_ids() == registered
    new_id = "DrillString-DocsProbe-v0"
    gym.register(id=new_id, entry_point="drill_env.envs.drill_string:DrillStringEnv",
                 vector_entry_point="drill_env.envs.vector:DrillStringVectorEnv",
                 max_episode_steps=20, kwargs={"action_set": "absorber"})
    try:
        assert new_id in gen.env_ids()
        page = gen.env_page(new_id)
        assert page.startswith(f"# `{new_id}`") and "Box(-1.0, 1.0, (2,), float32)" in page
        assert "`action_set='absorber'`" in page and "| Episode length | 20 control steps |" in page
        assert f"[`{new_id}`]({new_id}.md)" in gen.env_index(gen.env_ids())
    finally:
        del gym.registry[new_id]
    assert new_id not in gen.env_ids()


def test_cli_reference_covers_every_command():
    """The command-line reference documents every installed ``drill-env-*`` command from
    its module's ``build_parser``."""
    import tomllib

    gen = _gen_env_pages()
    scripts = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["scripts"]
    modules = {target.split(":")[0].rsplit(".", 1)[1] for target in scripts.values()}
    assert set(gen.cli_modules()) == modules
    page = gen.cli_page()
    for name in modules:
        assert f":module: agents.cli.{name}\n   :func: build_parser" in page


def test_main_env_page_carries_the_moved_docstring_notes(tmp_path, monkeypatch):
    """The paragraphs moved out of the env's docstring (docs/_moved/env_docstring.md) are
    placed on the main rig's page, under its headings; the other pages do not repeat them."""
    gen = _gen_env_pages()
    monkeypatch.setattr(gen, "DOCS", tmp_path)
    (tmp_path / "_moved").mkdir()
    (tmp_path / "_moved" / "env_docstring.md").write_text(
        "# Why the absorber law\n\nSee :class:`drill_env.sim.params.Absorber`.\n")
    page = gen.env_page(gen.MAIN_ID)
    assert "## Notes\n\n### Why the absorber law" in page
    assert "{class}`drill_env.sim.params.Absorber`" in page
    assert "Why the absorber law" not in gen.env_page("DrillString-Absorber-v0")
