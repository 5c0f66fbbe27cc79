"""Sphinx configuration of the drill_env documentation (built by ``docs/build.sh``)."""

from __future__ import annotations

import os
import sys
from pathlib import Path

DOCS = Path(__file__).resolve().parent
ROOT = DOCS.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(DOCS))

import gen_env_pages  # noqa: E402  (docs/gen_env_pages.py)

import drill_env  # noqa: E402

project = "drill-env"
author = "the drill-env developers"
copyright = "2026, the drill-env developers"
release = version = drill_env.__version__

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.doctest",
    "sphinx.ext.mathjax",
    "sphinx.ext.viewcode",
    "numpydoc",
    "sphinxarg.ext",
]

source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
root_doc = "index"
exclude_patterns = ["_build", "_moved", "build.sh", "**/*.meta.json", "README.md"]
myst_enable_extensions = ["dollarmath", "amsmath", "colon_fence", "deflist"]
myst_heading_anchors = 3

# The docstrings cite many private helpers and numpy/gymnasium objects by role; a role
# whose target is not documented renders as code (no cross-reference, no warning).
nitpicky = False
# The build needs no network: no intersphinx inventories.

# a package's re-exports are documented where they are defined (``ignore-module-all``)
autodoc_default_options = {"members": True, "show-inheritance": True,
                           "ignore-module-all": True}
autodoc_member_order = "bysource"
autodoc_typehints = "none"
# Gymnasium's docstrings of the methods an env overrides are not in numpydoc's format
autodoc_inherit_docstrings = False
autosummary_generate = False
numpydoc_show_class_members = False
numpydoc_validation_checks: set[str] = set()
numpydoc_xref_param_type = False

# Only the explicit ``testcode``/``doctest`` blocks of the pages run (the docstrings'
# examples are run by the test suite, tests/test_docs.py and others)
doctest_test_doctest_blocks = ""
# Tutorials run as doctests (``sphinx -b doctest``, the second step of docs/build.sh).
doctest_global_setup = """
import os
os.environ.setdefault("OMP_NUM_THREADS", "1")
"""

html_theme = "furo"
html_title = f"drill-env {release}"
html_static_path: list[str] = []
html_show_sourcelink = False

suppress_warnings = ["myst.header"]


def _markdown_docstring(app, what, name, obj, options, lines):
    """Docstrings written in Markdown (the env's, Gymnasium-style) are rendered on the
    generated env pages; autodoc shows a pointer there instead of misreading them as RST."""
    if any(line.startswith("## ") for line in lines):
        first = "DrillString-v0"
        lines[:] = [f"The contract (spaces, reward, episode end, arguments) is rendered on "
                    f"the environment pages: :doc:`/envs/{first}`.", ""]


def setup(app):
    gen_env_pages.write_all(DOCS)
    app.connect("autodoc-process-docstring", _markdown_docstring)
    return {"parallel_read_safe": True}
