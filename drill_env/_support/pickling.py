"""Pickling support: environments and simulators that step after a trip through Ray.

Ray's object store (``ray.put``/``ray.get``, task arguments, actor state) unpickles
numpy arrays zero-copy, as *read-only* views of the shared buffer.  The numba kernels
write their state arrays in place, so an env whose arrays came back read-only fails
on its first step (a numba ``TypingError``: ``setitem(readonly array ...)``).

:class:`OwnsArrays` is the mixin of the classes that hold such arrays
(:class:`~drill_env.envs.drill_string.DrillStringEnv`, :class:`~drill_env.envs.vector.DrillStringVectorEnv`,
:class:`~drill_env.models.task.ModelCore`, :class:`~drill_env.models.base.ModelSimulator`):
on unpickling (``__setstate__``) every read-only array reachable from the object
(through the package's own objects, dicts, lists and tuples) is replaced by a
writable copy, and the check runs once more before the first write
(:meth:`OwnsArrays._own_arrays`, called by ``reset``/``step``/``advance``), in case
the arrays were made read-only after the load.  Copies keep the values bit for bit,
the memory layout and the sharing (an array referenced twice is copied once), so the
unpickled object continues exactly as the original would.  Writable arrays are
left alone (no copy after a plain ``pickle.loads`` or ``copy.deepcopy``).
"""

from __future__ import annotations

import dataclasses

import numpy as np

__all__ = ["own_arrays", "OwnsArrays"]


def _walked(obj) -> bool:
    """Objects whose attributes are searched: the package's own, and dataclasses."""
    mod = getattr(type(obj), "__module__", "") or ""
    return (mod == "drill_env" or mod.startswith("drill_env.")
            or (dataclasses.is_dataclass(obj) and not isinstance(obj, type)))


def own_arrays(obj) -> int:
    """Replace, in place, every read-only numpy array reachable from the attributes of
    ``obj`` by a writable copy (same values, dtype and memory order); returns how many
    were copied.  Followed: ``obj`` itself, the attributes of ``drill_env`` objects and
    dataclasses, dict values, list and tuple items (a tuple holding a copied array is
    rebuilt)."""
    memo: dict[int, tuple] = {}  # id -> (original, replacement): originals kept alive
    copied = 0

    def fix(v):
        nonlocal copied
        hit = memo.get(id(v))
        if hit is not None:
            return hit[1]
        if isinstance(v, np.ndarray):
            new = v
            if not v.flags.writeable:
                new = np.array(v, copy=True, order="K")
                copied += 1
            memo[id(v)] = (v, new)
            return new
        memo[id(v)] = (v, v)  # cycles end here
        if isinstance(v, dict):
            for k, x in list(v.items()):
                y = fix(x)
                if y is not x:
                    v[k] = y
        elif isinstance(v, list):
            for i, x in enumerate(v):
                y = fix(x)
                if y is not x:
                    v[i] = y
        elif isinstance(v, tuple):
            items = [fix(x) for x in v]
            if any(a is not b for a, b in zip(items, v)):
                new = type(v)(*items) if hasattr(v, "_fields") else type(v)(items)
                memo[id(v)] = (v, new)
                return new
        elif hasattr(v, "__dict__") and _walked(v):
            _fix_attrs(v)
        return v

    def _fix_attrs(o) -> None:
        d = vars(o)
        for k, x in list(d.items()):
            y = fix(x)
            if y is not x:
                d[k] = y  # through __dict__: frozen dataclasses too

    memo[id(obj)] = (obj, obj)
    _fix_attrs(obj)
    return copied


class OwnsArrays:
    """Mixin: after unpickling, the object's arrays are writable (see the module
    docstring).  ``reset``/``step`` (or ``advance``) call :meth:`_own_arrays` first."""

    _arrays_owned = True  #: False from unpickling until the next :meth:`_own_arrays`

    def __setstate__(self, state):
        slots = None
        if isinstance(state, tuple) and len(state) == 2:  # (dict, slots) of __getstate__
            state, slots = state
        self.__dict__.update(state or {})
        for k, v in (slots or {}).items():
            setattr(self, k, v)
        own_arrays(self)
        self._arrays_owned = False

    def _own_arrays(self) -> None:
        """Copy the arrays made read-only since unpickling (once; then a flag test)."""
        if not self._arrays_owned:
            own_arrays(self)
            self._arrays_owned = True
