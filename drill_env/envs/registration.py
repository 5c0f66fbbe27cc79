"""Gymnasium registration of the drilling environments (run on ``import drill_env``).

Every id is the one environment layer, :class:`~drill_env.envs.drill_string.DrillStringEnv`
(``entry_point``), with a ``vector_entry_point``, so ``gym.make_vec(id, num_envs=N)``
builds the native :class:`~drill_env.envs.vector.DrillStringVectorEnv`;
``gym.make("drill_env:DrillString-v1")`` imports the package itself.

=============================  ==============================================================
id                             configuration
=============================  ==============================================================
``DrillString-v1``             the Kamel 2025 rig, all four actions (V_CD, V_c, K_mr, C_mr),
                               full observation, a seeded start (:data:`SEEDED_START`);
                               keyword options select the rest, e.g.
                               ``gym.make("DrillString-v1", action_set="absorber")``
``DrillString-Absorber-v1``    ``action_set="absorber"``: K_mr, C_mr at the nominal voltages
``DrillString-Surface-v1``     ``action_set="surface"``: V_CD, V_c with the absorber held
                               (rigid 100 %/100 % unless ``kmr_pct``/``cmr_pct`` say so)
``DrillString-Rig4DOF-v1``     the 4-DOF rig without absorber (Eliyathamby 2016): the main
                               rig with the bit rigid on the BHA
                               (``params=RigParams.rig4dof()``), ``action_set="surface"``
``DrillString-RGD-v1``         ``model="rgd"``: Richard-Germay-Detournay
``DrillString-Besselink-v1``   ``model="besselink"``: Besselink et al. 2011
``DrillString-Liu8DOF-v1``     ``model="liu8dof"``: Liu et al. 2013, when its module exists
``...-v0``                     the same configurations as first released: the main rig's
                               start is the paper's deterministic one whatever the seed,
                               and the registered ``TimeLimit`` is fixed (1200 steps; the
                               variants' 600) whatever ``episode_s``/``episode_steps``
=============================  ==============================================================

The ``-v1`` ids register no ``max_episode_steps``: the env truncates by itself after
``episode_s / control_dt`` steps (a variant's ``episode_steps``), and
``env.spec.max_episode_steps`` reports that number, so it follows ``episode_s``.
``gym.make(id, max_episode_steps=N)`` adds a ``TimeLimit`` that can only shorten an
episode.  The variants' ``-v1`` ids differ from their ``-v0`` only in this: their start
was already drawn from the seed (the stationary motion with a seeded kick).
"""

from __future__ import annotations

import gymnasium as gym

from ..sim.params import RigParams

MAX_EPISODE_STEPS = 1200  #: the ``-v0`` main-rig ids' registered TimeLimit
#: the ``-v1`` main-rig ids' start: the benchmark protocol's seeded start
#: (:func:`drill_env.task.rig.seeded_start`), the rock a further U[0, 1 mm] below the
#: hanging bit (whole micrometres) and a further U[0, 5 s] under the nominal inputs
#: (whole milliseconds)
SEEDED_START = {"start_gap_mm_max": 1.0, "start_extra_s_max": 5.0}
_CONFIGS = {
    "DrillString": {},
    "DrillString-Absorber": {"action_set": "absorber"},
    "DrillString-Surface": {"action_set": "surface"},
    "DrillString-Rig4DOF": {"action_set": "surface", "params": RigParams.rig4dof()},
}
ENV_IDS = {f"{name}-v0": dict(kw) for name, kw in _CONFIGS.items()}  #: the -v0 main-rig ids
ENV_IDS_V1 = {f"{name}-v1": dict(kw, **SEEDED_START) for name, kw in _CONFIGS.items()}


def register_envs() -> None:
    """Register the ids of :data:`ENV_IDS`, :data:`ENV_IDS_V1` and of
    :data:`drill_env.models.ENV_IDS` with their ``-v1`` (those whose model module
    exists; idempotent)."""
    from ..models import ENV_IDS as MODEL_IDS, model_available
    from ..models.task import DEFAULT_EPISODE_STEPS

    ids = [(k, dict(v), MAX_EPISODE_STEPS) for k, v in ENV_IDS.items()]
    ids += [(k, dict(v), None) for k, v in ENV_IDS_V1.items()]
    for k, key in MODEL_IDS.items():
        if model_available(key):
            ids += [(k, {"model": key}, DEFAULT_EPISODE_STEPS),
                    (k.removesuffix("-v0") + "-v1", {"model": key}, None)]
    for env_id, kwargs, steps in ids:
        if env_id in gym.registry:
            continue
        gym.register(id=env_id, entry_point="drill_env.envs.drill_string:DrillStringEnv",
                     vector_entry_point="drill_env.envs.vector:DrillStringVectorEnv",
                     max_episode_steps=steps, kwargs=kwargs)


register_envs()
