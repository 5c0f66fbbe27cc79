"""Controllers for the literature's variant models (:mod:`drill_env.models`) and their
benchmark rows.

The variants' inputs are the top-drive speed and the hook load (RGD, Liu) or the top
feed (Besselink), not the rig's motor voltages, so the main rig's controllers do not
apply.  Two controllers make sense on all of them:

* :class:`ModelOpenLoop` -- the nominal inputs (the stationary drilling motion's),
  held: the model's own stick-slip / bit-bounce behaviour.
* :class:`TopDriveImpedance` -- SoftTorque's principle on the top drive: the top
  speed yields to the string torque, ``w_top = w_nom - g (twist - twist_op)``, so the
  top end absorbs the torsional wave instead of reflecting it.  The gain is the
  stick-slip mode's ``g = k / Z = sqrt(k / J)`` per radian of twist (:data:`TWIST`),
  ``Z = sqrt(k J)`` the impedance of the top spring ``k`` against the BHA inertia
  ``J``: 1 in the dimensionless RGD/Besselink scaling, ``sqrt(k_t / J_2)`` = 2.59
  rad/s per rad for the Liu model.  The other inputs are held.

Measured (``start="developed"``, seed 0, the registered episode): RGD SI 0.404 open loop
vs 0.051 (0.16 at g = 0.1, 0.035 at g = 3); Liu 1.74 (stick 33 %) vs 1.44 (stick 4.8 %)
at g = 2.5 -- a chaotic figure, and a bimodal outcome: over seeds 0-9 7 of 10 starts
drill with 0-5 % stick, 3 stall into 13-17 % (37-38 % on another BLAS kernel's last
bits), SI 1.37-1.48 against 1.73-1.80 open loop; with the pipe's upper half,
``sqrt(k_t / J_1)`` = 6.36, the loop stalls the bit (stick 98 %: a lower SI, 0.99, of a
rig that does not drill -- read the stick fraction beside the SI); Besselink 1.50 vs
1.37 -- its instability is axial (the delay-driven axial stick-slip), which the
top-speed loop cannot reach.

>>> import gymnasium as gym, drill_env
>>> env = gym.make("DrillString-RGD-v0")
>>> ctrl = TopDriveImpedance.from_env(env)
>>> round(ctrl.gain, 3), ctrl.twist
(1.0, ('theta_top', 'theta'))
"""

from __future__ import annotations

import math
import time

import numpy as np

__all__ = ["ModelOpenLoop", "TopDriveImpedance", "TWIST", "VARIANT_IDS", "CONTROLLERS",
           "run_variant", "variant_markdown"]

#: model key -> (top-angle state, string-angle state next to it) whose difference is the
#: twist of the top spring
TWIST = {"rgd": ("theta_top", "theta"), "besselink": ("theta_top", "theta"),
         "liu8dof": ("th0", "phi1")}
#: the variant envs of the benchmark's ``--variants`` table
VARIANT_IDS = ("DrillString-RGD-v0", "DrillString-Besselink-v0", "DrillString-Liu8DOF-v0")


def _model_key(model) -> str:
    from drill_env.models import MODELS

    cls = f"{type(model).__module__}:{type(model).__name__}"
    for key, target in MODELS.items():
        if target == cls:
            return key
    raise ValueError(f"{cls} is not a registered variant model")


class ModelOpenLoop:
    """The nominal inputs, held (action 0 on every channel of a variant env)."""

    name = "open_loop"

    def __init__(self, env):
        self.env = env.unwrapped
        self.shape = self.env.action_space.shape

    @classmethod
    def from_env(cls, env, **kwargs):
        return cls(env, **kwargs)

    def reset(self, seed=None):
        pass

    def act(self, obs, info):
        return np.zeros(self.shape, dtype=np.float32)


class TopDriveImpedance(ModelOpenLoop):
    """Top speed ``w_nom - gain (twist - twist_op)`` on the first action channel (the
    top speed), the other inputs held (see the module docstring).

    Parameters
    ----------
    env : DrillStringEnv of a variant model
        A variant env whose first action input is the top speed.
    gain : float, optional
        ``g`` [top-speed units per radian of twist]; default ``sqrt(k / J)`` of
        the model's top spring against the BHA inertia.
    """

    name = "top_drive_impedance"

    def __init__(self, env, gain: float | None = None):
        super().__init__(env)
        m = self.env.model
        key = _model_key(m)
        self.twist = TWIST[key]
        names = list(m.state_names)
        self._i = tuple(names.index(s) for s in self.twist)
        if gain is None:
            gain = math.sqrt(m.params.k_t / m.params.J_2) if key == "liu8dof" else 1.0
        if not (math.isfinite(gain) and gain >= 0.0):
            raise ValueError(f"gain must be a finite number >= 0, got {gain!r}")
        self.gain = float(gain)
        st = m.stationary(64)
        self.twist_op = float(st.y[self._i[0]] - st.y[self._i[1]])
        k0 = list(m.input_names).index(self.env.action_names[0])
        lo, hi = m.input_bounds()
        self.nom, self.span_up, self.span_dn = (float(m.nominal_inputs()[k0]),
                                                float(hi[k0]), float(lo[k0]))

    def act(self, obs, info):
        s = info
        dw = -self.gain * (s[self.twist[0]] - s[self.twist[1]] - self.twist_op)
        span = (self.span_up - self.nom) if dw > 0 else (self.nom - self.span_dn)
        a = np.zeros(self.shape, dtype=np.float32)
        a[0] = np.clip(dw / span, -1.0, 1.0)
        return a


#: the controllers of the variant table, in order
CONTROLLERS = {"open_loop": ModelOpenLoop, "top_drive_impedance": TopDriveImpedance}


def run_variant(env_id: str, controller: str, seed: int = 0) -> dict:
    """One episode of ``controller`` on the variant ``env_id`` from its developed
    stick-slip start: the row ``env_id, controller, si_bha, si_bit, stick_fraction,
    off_bottom_fraction, steps, terminated, wall_s``."""
    import gymnasium as gym

    import drill_env  # noqa: F401  (registers the ids)

    if controller not in CONTROLLERS:
        raise ValueError(f"unknown variant controller {controller!r}; known: "
                         f"{', '.join(CONTROLLERS)}")
    t0 = time.perf_counter()
    env = gym.make(env_id, start="developed")
    ctrl = CONTROLLERS[controller].from_env(env)
    obs, info = env.reset(seed=seed)
    ctrl.reset(seed)
    steps, terminated = 0, False
    while True:
        obs, _, term, trunc, info = env.step(ctrl.act(obs, info))
        steps += 1
        if term or trunc:
            terminated = bool(term)
            break
    env.close()
    return {"env_id": env_id, "controller": controller, "si_bha": float(info["si_bha"]),
            "si_bit": float(info["si_bit"]), "stick_fraction": float(info["stick_fraction"]),
            "off_bottom_fraction": float(info["off_bottom_fraction"]), "steps": steps,
            "terminated": terminated, "wall_s": time.perf_counter() - t0}


def variant_markdown(rows: list[dict]) -> str:
    """The variant rows as a Markdown table (one line per env and controller)."""
    lines = ["| variant | controller | SI bha | SI bit | stick % | off-bottom % |",
             "|---|---|---:|---:|---:|---:|"]
    for r in rows:
        lines.append(f"| {r['env_id']} | {r['controller']}"
                     + (" (terminated)" if str(r["terminated"]) == "True" else "")
                     + f" | {r['si_bha']:.4f} | {r['si_bit']:.4f} | "
                     f"{100 * r['stick_fraction']:.1f} | {100 * r['off_bottom_fraction']:.1f} |")
    return "\n".join(lines) + "\n"
