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
