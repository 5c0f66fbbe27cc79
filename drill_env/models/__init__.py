"""The literature's other drilling models as variants of the main rig (issue 6).

Each variant reuses the main model's machinery -- the bit-rock law
(:func:`drill_env.sim.bitrock.bit_forces`), the angle-domain regenerative delay
(:mod:`drill_env.sim.bottomhole`), the ROS34PW2 integrator (:mod:`drill_env.models.kernel`,
built from the pieces of :func:`drill_env.sim.dynamics.advance`) and one Gymnasium
environment layer (:class:`drill_env.envs.drill_string.DrillStringEnv` with ``model=key``, over the
task :class:`drill_env.models.task.ModelCore`) -- and adds only its equations and
parameters (the contract: :mod:`drill_env.models.base`).  The ids are registered by
:func:`drill_env.envs.registration.register_envs`.

==============  ==========================================  ===============================
key             model                                       Gymnasium id
==============  ==========================================  ===============================
``rgd``         Richard-Germay-Detournay (Germay et al.)     ``DrillString-RGD-v0``
``besselink``   Besselink, van de Wouw & Nijmeijer 2011      ``DrillString-Besselink-v0``
``liu8dof``     Liu, Vlajic, Long & Balachandran 2013        ``DrillString-Liu8DOF-v0``
                (registered when its module exists)
==============  ==========================================  ===============================
"""

from __future__ import annotations

import importlib
import importlib.util

#: model key -> "module:Class" (imported on first use)
MODELS = {
    "rgd": "drill_env.models.rgd:RGDModel",
    "besselink": "drill_env.models.besselink:BesselinkModel",
    "liu8dof": "drill_env.models.liu8dof:Liu8DOFModel",
}

#: Gymnasium id -> model key
ENV_IDS = {
    "DrillString-RGD-v0": "rgd",
    "DrillString-Besselink-v0": "besselink",
    "DrillString-Liu8DOF-v0": "liu8dof",
}


def model_class(key: str):
    """The :class:`~drill_env.models.base.Model` subclass registered as ``key``."""
    if key not in MODELS:
        raise ValueError(f"unknown model {key!r}; known: {sorted(MODELS)}")
    mod, cls = MODELS[key].split(":")
    return getattr(importlib.import_module(mod), cls)


def make_model(key: str, params=None, **changes):
    """An instance of model ``key`` (``params`` and field changes as in ``Model``)."""
    return model_class(key)(params, **changes)


def model_available(key: str) -> bool:
    """Whether model ``key``'s module exists (its Gymnasium id is then registered)."""
    mod = MODELS[key].split(":")[0]
    try:
        return importlib.util.find_spec(mod) is not None
    except (ImportError, ValueError):
        return False
