"""Composite controllers: the surface drives from one controller, the absorber from
another.

A rig's torsional controller (SoftTorque, LQR, ...) acts on the table and drawworks
voltages; the semi-active absorber is a separate device above the bit.  The two are
designed independently in practice and combine naturally:
:class:`Composite` takes the ``surface`` channels ``(V_CD, V_c)`` of one registered
controller and the ``absorber`` channels ``(K_mr, C_mr)`` of another (see
``drill_env.task.rig.ACTION_SETS``), both built for the same env and fed the same
observation and ``info`` every step.

>>> from agents.controllers import registry
>>> env = registry.make_env("soft_torque_absorber", episode_s=5.0)
>>> ctrl = registry.make("soft_torque_absorber", env, quick=True)
>>> ctrl.parts[0].name, ctrl.parts[1].name
('soft_torque', 'fixed_absorber')

The registered ``soft_torque_absorber`` is SoftTorque on the table plus the absorber
held at a setting tuned *with SoftTorque in the loop* (``closed_loop_grid``: a grid
search of the episode SI over ``K_mr x C_mr``, each point one env episode of the
composite).  The closed-loop tuning matters: at the default scenario over 25 s,
SoftTorque with the absorber at K 0.3 %/C 25 % has SI (BHA) 0.35, at K 0.6 % 1.24
and at K 1 % (the open-loop grid's choice over 25 s) 1.04, against 0.77 for
SoftTorque alone and 0.66 for the absorber alone -- the soft absorber calms the
axial BHA motion the torsional loop cannot reach (``agents/controllers/lqr.py``: the axial
bit-bounce root stays unstable under any surface torsional controller), SoftTorque
removes the stick-slip cycle that survives the absorber alone, and some pairings
excite each other.
"""

from __future__ import annotations

import numpy as np

from drill_env.task.rig import ACTION_SETS

from .base import Controller

__all__ = ["Composite"]


class Composite(Controller):
    """Surface channels from controller ``surface``, absorber channels from ``absorber``.

    Parameters
    ----------
    env : gymnasium.Env
        A ``DrillString`` env with ``action_set="full"``.
    obs_mode : {"full", "surface"}
        Passed on: both parts run in it (each must support it).
    surface, absorber : str
        Registered controller names (:mod:`agents.controllers.registry`); both must be
        ``action_set="full"`` controllers.
    surface_kw, absorber_kw : dict, optional
        Extra ``from_env`` keyword arguments of each part.
    quick : bool
        Build the parts with their ``--quick`` tuning (cheaper grid search).
    closed_loop_grid : (k_pcts, c_pcts), optional
        Tune the absorber part's ``k_pct``/``c_pct`` with the surface part in the
        loop: one episode of the composite per grid point (from the env's reset with
        ``seed=0``), the lowest SI (BHA) wins (ties: the first in grid order).  The
        result is in ``tuning`` (``k_pct``, ``c_pct``, ``si``, ``grid``).  Ignored
        when ``absorber_kw`` gives both ``k_pct`` and ``c_pct``.
    """

    name = "composite"
    action_set = "full"

    def __init__(self, env, obs_mode: str = "full", surface: str = "soft_torque",
                 absorber: str = "fixed_absorber", surface_kw: dict | None = None,
                 absorber_kw: dict | None = None, quick: bool = False,
                 closed_loop_grid=None):
        super().__init__(env, obs_mode)
        from . import registry

        self.tuning = None
        fixed = {"k_pct", "c_pct"} <= set(absorber_kw or {})
        if closed_loop_grid is not None and not fixed:
            self.tuning = self._tune(env, obs_mode, surface, absorber, surface_kw,
                                     absorber_kw, closed_loop_grid)
            absorber_kw = dict(absorber_kw or {}, k_pct=self.tuning["k_pct"],
                               c_pct=self.tuning["c_pct"])
        self.parts = (registry.make(surface, env, quick=quick, **dict(surface_kw or {})),
                      registry.make(absorber, env, quick=quick, **dict(absorber_kw or {})))
        for part in self.parts:
            if part.action_set != "full":
                raise ValueError(f"composite part {part.name!r} has action_set "
                                 f"{part.action_set!r}; both parts must be 'full'")
        self._channels = (np.array(ACTION_SETS["surface"]), np.array(ACTION_SETS["absorber"]))

    @classmethod
    def _tune(cls, env, obs_mode, surface, absorber, surface_kw, absorber_kw, grid) -> dict:
        from .runner import run_episode

        k_pcts, c_pcts = (tuple(float(v) for v in g) for g in grid)
        if not k_pcts or not c_pcts:
            raise ValueError(f"closed_loop_grid needs non-empty (k_pcts, c_pcts), got {grid!r}")
        si = np.full((len(k_pcts), len(c_pcts)), np.inf)
        for i, k in enumerate(k_pcts):
            for j, c in enumerate(c_pcts):
                ctrl = cls(env, obs_mode, surface, absorber, surface_kw,
                           dict(absorber_kw or {}, k_pct=k, c_pct=c))
                m = run_episode(env, ctrl, seed=0).metrics
                if not m["terminated"] and np.isfinite(m["si_bha"]):
                    si[i, j] = m["si_bha"]
        i, j = divmod(int(np.argmin(si)), len(c_pcts))
        return {"k_pct": k_pcts[i], "c_pct": c_pcts[j], "si": float(si[i, j]),
                "grid": si.tolist(), "k_pcts": list(k_pcts), "c_pcts": list(c_pcts)}

    def reset(self, seed: int | None = None) -> None:
        for part in self.parts:
            part.reset(seed=seed)

    def act(self, obs, info):
        a = np.empty(4, dtype=np.float32)
        for part, ch in zip(self.parts, self._channels):
            a[ch] = part.act(obs, info)[ch]
        return a
