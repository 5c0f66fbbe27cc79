"""A sweep's points: a :class:`Spec` (fixed values, a grid, random draws and a master
seed; the format is in :mod:`agents.sweep`) validated into :class:`Point` objects, each
with its key and its seed.  :func:`load_spec` reads one from a file through
:func:`agents.documents.read_document`.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from agents.documents import read_document
from agents.sweep.kinds import KINDS, REQUIRED, SpecError, _as_float, _integer, kind

SPEC_KEYS = ("name", "description", "kind", "seed", "fixed", "grid", "random", "samples")
MAX_POINTS = 100_000  #: points of one spec (samples x grid), checked before any runs


# -- the spec ------------------------------------------------------------------------------
@dataclass(frozen=True)
class Point:
    """One point of a sweep: its index, its key (a hash of the kind and the resolved
    parameters) and the parameters (every one of the kind's, ``seed`` included)."""

    index: int
    key: str
    params: dict


def _point_key(kind_name: str, params: dict) -> str:
    text = json.dumps({"kind": kind_name, **params}, sort_keys=True, default=str)
    return hashlib.sha1(text.encode()).hexdigest()[:16]


def _derived_seed(seed: int, index: int) -> int:
    return int(np.random.SeedSequence([seed, index]).generate_state(1)[0])


def _plain(v):
    """YAML/numpy values as plain JSON-able Python values."""
    if isinstance(v, (np.floating, np.integer, np.bool_)):
        return v.item()
    if isinstance(v, (list, tuple)):
        return [_plain(x) for x in v]
    if isinstance(v, dict):
        return {str(k): _plain(x) for k, x in v.items()}
    return v


@dataclass(frozen=True)
class Spec:
    """A validated sweep (see the module docstring for the format).

    Build one with :meth:`from_dict` (or :func:`load_spec` for a file); the
    constructor does not validate.
    """

    kind: str
    fixed: dict = field(default_factory=dict)
    grid: dict = field(default_factory=dict)
    random: dict = field(default_factory=dict)
    samples: int = 1
    seed: int = 0
    name: str = "sweep"
    description: str = ""

    @classmethod
    def from_dict(cls, d: dict, name: str | None = None) -> "Spec":
        """Validate ``d`` (unknown keys, types, ranges of every point); raise
        :class:`SpecError` with a message naming the offending key or value."""
        if not isinstance(d, dict):
            raise SpecError(f"a sweep spec is a mapping of {', '.join(SPEC_KEYS)}; got "
                            f"{type(d).__name__}")
        d = _plain(d)
        unknown = [k for k in d if k not in SPEC_KEYS]
        if unknown:
            raise SpecError(f"unknown spec key(s) {', '.join(map(repr, unknown))}; "
                            f"known: {', '.join(SPEC_KEYS)}")
        if "kind" not in d:
            raise SpecError(f"the spec needs 'kind' (one of {', '.join(KINDS)})")
        k = kind(d["kind"])
        sections = {}
        for sec in ("fixed", "grid", "random"):
            v = d.get(sec) or {}
            if not isinstance(v, dict):
                raise SpecError(f"'{sec}' must be a mapping of parameter names")
            for pname in v:
                if pname != "seed" and pname not in k.params:
                    raise SpecError(f"{sec}: unknown parameter {pname!r} for kind "
                                    f"{k.name!r}; known: seed, {', '.join(k.params)}")
            sections[sec] = dict(v)
        seen = {}
        for sec, v in sections.items():
            for pname in v:
                if pname in seen:
                    raise SpecError(f"parameter {pname!r} is in both '{seen[pname]}' and "
                                    f"'{sec}'")
                seen[pname] = sec
        for pname, values in sections["grid"].items():
            if not isinstance(values, list) or not values:
                raise SpecError(f"grid: {pname!r} must be a non-empty list of values")
            if len({json.dumps(x, sort_keys=True) for x in values}) != len(values):
                raise SpecError(f"grid: {pname!r} lists a value twice: {values}")
        for pname, dist in sections["random"].items():
            _check_dist(pname, dist)
        samples = d.get("samples", 1 if not sections["random"] else None)
        if samples is None:
            raise SpecError("'random' needs 'samples' (the number of draws)")
        if isinstance(samples, bool) or not isinstance(samples, int) or samples < 1:
            raise SpecError(f"'samples' must be an integer >= 1, got {samples!r}")
        if samples > MAX_POINTS:
            raise SpecError(f"'samples' must be in [1, {MAX_POINTS}], got {samples}")
        if samples != 1 and not sections["random"]:
            raise SpecError("'samples' goes with 'random' (grid points are not repeated; "
                            "put a 'seed' list in the grid to repeat them)")
        seed = d.get("seed", 0)
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            raise SpecError(f"'seed' must be an integer >= 0, got {seed!r}")
        for key in ("name", "description"):
            if key in d and not isinstance(d[key], str):
                raise SpecError(f"{key!r} must be a string")
        spec = cls(k.name, sections["fixed"], sections["grid"], sections["random"],
                   int(samples), int(seed), str(d.get("name") or name or "sweep"),
                   str(d.get("description", "")))
        if len(spec) > MAX_POINTS:  # before validating (or running) any of them
            raise SpecError(f"the spec has {len(spec)} points (samples x grid); at most "
                            f"{MAX_POINTS}")
        spec.points()  # every point's values checked before anything runs
        return spec

    def to_dict(self) -> dict:
        return {"name": self.name, "description": self.description, "kind": self.kind,
                "seed": self.seed, "fixed": self.fixed, "grid": self.grid,
                "random": self.random, "samples": self.samples}

    @property
    def hash(self) -> str:
        """A hash of everything that determines the points and their order (not the
        name, the description or the order of the ``fixed`` values)."""
        d = {"kind": self.kind, "seed": self.seed, "samples": self.samples,
             "fixed": sorted(self.fixed.items()), "grid": list(self.grid.items()),
             "random": [(k, sorted(v.items())) for k, v in self.random.items()]}
        return hashlib.sha1(json.dumps(d).encode()).hexdigest()[:16]

    def __len__(self) -> int:
        return self.samples * math.prod(len(v) for v in self.grid.values())

    def points(self) -> list[Point]:
        """Every point, in a fixed order (the grid's product, last axis fastest, times
        the random draws), each validated; :class:`SpecError` names a bad one."""
        k = kind(self.kind)
        rng = np.random.default_rng(self.seed)
        draws = {p: _draw(rng, dist, self.samples) for p, dist in self.random.items()}
        axes = list(self.grid)
        out, keys = [], set()
        combos = itertools.product(*(self.grid[a] for a in axes))
        for i, (combo, s) in enumerate(itertools.product(combos, range(self.samples))):
            raw = {**self.fixed, **dict(zip(axes, combo)),
                   **{p: v[s] for p, v in draws.items()}}
            params = {}
            for pname, par in k.params.items():
                v = raw.get(pname, par.default)
                if v is REQUIRED:
                    raise SpecError(f"kind {k.name!r} needs the parameter {pname!r} "
                                    f"(in 'fixed', 'grid' or 'random')")
                try:
                    params[pname] = par.check(v) if v is not None else None
                except ValueError as exc:
                    msg = str(exc) if str(exc).startswith(pname) else f"{pname} {exc}"
                    raise SpecError(f"point {i} ({_describe(raw)}): {msg}") from None
            try:
                params["seed"] = (_integer(0)(raw["seed"]) if "seed" in raw
                                  else _derived_seed(self.seed, i))
                k.checks(params)
            except ValueError as exc:
                raise SpecError(f"point {i} ({_describe(raw)}): {exc}") from None
            key = _point_key(k.name, params)
            if key in keys:
                raise SpecError(f"point {i} ({_describe(raw)}) repeats an earlier point")
            keys.add(key)
            out.append(Point(i, key, params))
        return out


def _describe(raw: dict) -> str:
    return ", ".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}"
                     for k, v in raw.items()) or "defaults"


def _check_dist(pname: str, dist) -> None:
    if not isinstance(dist, dict):
        raise SpecError(f"random: {pname!r} must be {{low: .., high: .., log: bool}} or "
                        f"{{choice: [..]}}, got {dist!r}")
    if "choice" in dist:
        if set(dist) != {"choice"} or not isinstance(dist["choice"], list) \
                or not dist["choice"]:
            raise SpecError(f"random: {pname!r}: 'choice' takes a non-empty list and no "
                            "other key")
        return
    extra = set(dist) - {"low", "high", "log"}
    if extra or not {"low", "high"} <= set(dist):
        raise SpecError(f"random: {pname!r} needs 'low' and 'high' (and optionally 'log'), "
                        f"got keys {sorted(dist)}")
    try:
        lo, hi = _as_float(dist["low"]), _as_float(dist["high"])
    except ValueError as exc:
        raise SpecError(f"random: {pname!r}: low/high {exc}") from None
    if not lo < hi:
        raise SpecError(f"random: {pname!r}: low ({lo:g}) must be below high ({hi:g})")
    if not isinstance(dist.get("log", False), bool):
        raise SpecError(f"random: {pname!r}: 'log' must be true or false")
    if dist.get("log") and lo <= 0:
        raise SpecError(f"random: {pname!r}: a log-uniform range needs low > 0, got {lo:g}")


def _draw(rng: np.random.Generator, dist: dict, n: int) -> list:
    if "choice" in dist:
        return [dist["choice"][i] for i in rng.integers(len(dist["choice"]), size=n)]
    lo, hi = float(dist["low"]), float(dist["high"])
    if dist.get("log"):
        return [float(v) for v in np.exp(rng.uniform(math.log(lo), math.log(hi), n))]
    return [float(v) for v in rng.uniform(lo, hi, n)]


def load_spec(path) -> Spec:
    """Read (:func:`read_document`: size, encoding, no YAML aliases, nesting) and
    validate a spec file (``.yml``/``.yaml`` needs PyYAML; ``.json``)."""
    path = Path(path)
    doc = read_document(path, "spec", error=SpecError)
    try:
        return Spec.from_dict(doc, name=path.stem)
    except SpecError as exc:
        raise SpecError(f"{path}: {exc}") from None
    except RecursionError:
        raise SpecError(f"{path}: the spec nests too deeply") from None

