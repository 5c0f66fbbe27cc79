"""Files from outside, read as data: :func:`read_document` parses a YAML or JSON
document with a size cap, as UTF-8, without YAML anchors or aliases and with bounded
nesting, and raises one-line errors that name the file.  Shared by sweep specs
(:func:`agents.sweep.spec.load_spec`), training configs (:mod:`agents.rl.training`) and
Tune search spaces (``scripts/tune.py``).
"""

from __future__ import annotations

import json
from pathlib import Path

MAX_DOC_BYTES = 1_000_000  #: size of a spec or config file read by read_document
MAX_DOC_DEPTH = 32  #: nesting depth of its mappings and lists


def _too_deep(doc, limit: int) -> bool:
    stack = [(doc, 1)]
    while stack:
        node, depth = stack.pop()
        if isinstance(node, (dict, list)):
            if depth > limit:
                return True
            items = node.values() if isinstance(node, dict) else node
            stack.extend((v, depth + 1) for v in items)
    return False


def read_document(path, what: str = "document", error=ValueError,
                  max_bytes: int = MAX_DOC_BYTES,
                  max_depth: int = MAX_DOC_DEPTH):
    """The parsed content of a YAML (or ``.json``) file, read safely: at most
    ``max_bytes`` bytes (read no further), UTF-8, YAML without anchors or aliases (no
    "billion laughs" expansion), at most ``max_depth`` levels of nesting.  Any problem
    raises ``error`` (an exception class, default ``ValueError``) with a one-line
    message naming the file (``what`` names the kind of document)."""
    path = Path(path)
    try:
        with open(path, "rb") as fh:
            data = fh.read(max_bytes + 1)
    except OSError as exc:
        raise error(f"cannot read the {what} {path}: {exc.strerror or exc}") from None
    if len(data) > max_bytes:
        raise error(f"{path}: the {what} is larger than {max_bytes} bytes")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise error(f"{path}: the {what} is not UTF-8 text (byte {exc.start})") from None
    if path.suffix.lower() == ".json":
        try:
            doc = json.loads(text)
        except RecursionError:
            raise error(f"{path}: the {what} nests deeper than {max_depth} levels") from None
        except json.JSONDecodeError as exc:
            raise error(f"{path}: not valid JSON: {exc}") from None
    else:
        try:
            import yaml
        except ImportError:
            raise error(f"{path}: YAML files need PyYAML (pip install pyyaml), or "
                        "write it as .json") from None
        try:
            doc = yaml.load(text, Loader=_strict_loader(max_depth))  # noqa: S506 (safe)
        except yaml.YAMLError as exc:
            raise error(f"{path}: not valid YAML: {' '.join(str(exc).split())}") from None
        except RecursionError:
            raise error(f"{path}: the {what} nests deeper than {max_depth} levels") from None
    if _too_deep(doc, max_depth):
        raise error(f"{path}: the {what} nests deeper than {max_depth} levels")
    return doc


_LOADERS: dict = {}


def _strict_loader(max_depth: int):
    """A ``yaml.SafeLoader`` that refuses anchors and aliases and deep nesting."""
    if max_depth in _LOADERS:
        return _LOADERS[max_depth]
    import yaml
    from yaml.composer import ComposerError

    class StrictLoader(yaml.SafeLoader):
        _depth = 0

        def compose_node(self, parent, index):
            ev = self.peek_event()
            if isinstance(ev, yaml.AliasEvent) or getattr(ev, "anchor", None) is not None:
                raise ComposerError(None, None, "anchors and aliases (&, *) are not allowed",
                                    ev.start_mark)
            self._depth += 1
            try:
                if self._depth > max_depth:
                    raise ComposerError(None, None, f"nesting deeper than {max_depth} levels",
                                        ev.start_mark)
                return super().compose_node(parent, index)
            finally:
                self._depth -= 1

    _LOADERS[max_depth] = StrictLoader
    return StrictLoader

