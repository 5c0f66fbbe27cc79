"""Generated blocks of the README: text between ``<!-- NAME:start -->`` and
``<!-- NAME:end -->`` that a script writes and a test compares, never typed.

>>> text = "a\\n<!-- demo:start -->\\nold\\n<!-- demo:end -->\\nb"
>>> print(replace_block(text, "demo", "\\nnew\\n"))
a
<!-- demo:start -->
new
<!-- demo:end -->
b
>>> read_block(text, "demo")
'\\nold\\n'
"""

from __future__ import annotations

from pathlib import Path

__all__ = ["markers", "read_block", "replace_block", "update_file"]


def markers(name: str) -> tuple[str, str]:
    """The start and end markers of block ``name``."""
    return f"<!-- {name}:start -->", f"<!-- {name}:end -->"


def _span(text: str, name: str) -> tuple[int, int]:
    start, end = markers(name)
    if text.count(start) != 1 or text.count(end) != 1:
        raise ValueError(f"needs exactly one {start} and one {end}")
    i, j = text.index(start) + len(start), text.index(end)
    if j < i:
        raise ValueError(f"{end} comes before {start}")
    return i, j


def read_block(text: str, name: str) -> str:
    """The text between the markers of block ``name``."""
    i, j = _span(text, name)
    return text[i:j]


def replace_block(text: str, name: str, block: str) -> str:
    """``text`` with block ``name`` replaced by ``block``."""
    i, j = _span(text, name)
    return text[:i] + block + text[j:]


def update_file(path: Path, name: str, block: str, flag: str = "--update-readme") -> None:
    """Replace block ``name`` in the file at ``path`` (``ValueError`` without markers; a
    failed write is one line naming ``flag`` and the file)."""
    from agents.cli.common import writing

    path = Path(path)
    text = replace_block(path.read_text(), name, block)
    with writing(flag, path):
        path.write_text(text)
