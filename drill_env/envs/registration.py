"""Gymnasium registration of the drilling environments (run on ``import drill_env``).

=============================  =================================================================
id                             configuration
=============================  =================================================================
``DrillString-v0``             the Kamel 2025 rig, all four actions (V_CD, V_c, K_mr, C_mr),
                               full observation; keyword options select the rest, e.g.
                               ``gym.make("DrillString-v0", action_set="absorber", obs="surface")``
``DrillString-Absorber-v0``    ``action_set="absorber"``: K_mr, C_mr at the nominal voltages
``DrillString-Surface-v0``     ``action_set="surface"``: V_CD, V_c with the absorber held
                               (rigid 100 %/100 % unless ``kmr_pct``/``cmr_pct`` say otherwise)
``DrillString-Rig4DOF-v0``     the 4-DOF rig without absorber (Eliyathamby 2016): the main rig
                               with the bit rigid on the BHA (``params=RigParams.rig4dof()``),
                               ``action_set="surface"`` (V_CD, V_c).  ``action_set="full"``
                               is accepted with the absorber channels ignored (no absorber:
                               their actions have no effect; the observation's ``k_mr``,
                               ``c_mr`` entries show the held commands);
                               ``params=RigParams.thesis()`` is the thesis's parameter set
``DrillString-RGD-v0``         ``model="rgd"``: Richard-Germay-Detournay
``DrillString-Besselink-v0``   ``model="besselink"``: Besselink et al. 2011
``DrillString-Liu8DOF-v0``     ``model="liu8dof"``: Liu et al. 2013, when its
                               module exists
=============================  =================================================================

Every id is the one environment layer, :class:`~drill_env.envs.drill_string.DrillStringEnv`
(``entry_point``), and has a ``vector_entry_point``, so ``gym.make_vec(id, num_envs=N)``
builds the native :class:`~drill_env.envs.vector.DrillStringVectorEnv` (one core of
``N`` rows: one batched kernel call per step for the main rig);
``vectorization_mode="sync"``/``"async"`` wrap scalar envs instead.  The main rig's ids
have ``max_episode_steps=1200`` (60 s at the default 0.05 s control period), the
variants' the model task's ``episode_steps`` (600).
"""

from __future__ import annotations

import gymnasium as gym

from ..sim.params import RigParams

MAX_EPISODE_STEPS = 1200
ENV_IDS = {
    "DrillString-v0": {},
    "DrillString-Absorber-v0": {"action_set": "absorber"},
    "DrillString-Surface-v0": {"action_set": "surface"},
    "DrillString-Rig4DOF-v0": {"action_set": "surface", "params": RigParams.rig4dof()},
}


def register_envs() -> None:
    """Register the ids of :data:`ENV_IDS` and of :data:`drill_env.models.ENV_IDS`
    (those whose model module exists; idempotent)."""
    from ..models import ENV_IDS as MODEL_IDS, model_available
    from ..models.task import DEFAULT_EPISODE_STEPS

    ids = [(k, dict(v), MAX_EPISODE_STEPS) for k, v in ENV_IDS.items()]
    ids += [(k, {"model": key}, DEFAULT_EPISODE_STEPS) for k, key in MODEL_IDS.items()
            if model_available(key)]
    for env_id, kwargs, steps in ids:
        if env_id in gym.registry:
            continue
        gym.register(id=env_id, entry_point="drill_env.envs.drill_string:DrillStringEnv",
                     vector_entry_point="drill_env.envs.vector:DrillStringVectorEnv",
                     max_episode_steps=steps, kwargs=kwargs)


register_envs()
