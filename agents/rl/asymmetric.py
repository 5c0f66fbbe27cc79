"""Asymmetric actor-critic: in training the critic sees the rig's exact state, the actor
only what the rig measures.

Pinto, Andrychowicz, Welinder, Zaremba & Abbeel (2018), "Asymmetric Actor Critic for
Image-Based Robot Learning", RSS (arXiv:1710.06542): the value function is used only in
training, so it may take privileged inputs the deployed policy never has; a better value
estimate gives lower-variance advantages for the same policy class.  Here the privileged
input is the ``sensing="full"`` observation (every entry of
:data:`drill_env.task.rig.OBS_SPEC`, exact, at the control rate,
:meth:`drill_env.task.rig.DrillCore.exact_observation`), appended to the measured one
(``sensing="field"``: noisy surface signals and late MWD frames):

=================  ==================================================  ===================
part               input                                               used
=================  ==================================================  ===================
actor (policy)     the first ``actor_dims`` entries: the measured      training and
                   observation; the privileged entries are multiplied  deployment
                   by 0 before the actor's network
critic (value)     the whole vector: measured + exact state            training only
=================  ==================================================  ===================

The actor's output is therefore exactly independent of the privileged entries (tested),
and the deployed controller (:class:`agents.rl.sb3.SB3Policy`) feeds zeros there: it reads
only what the env's sensing preset gives.  The policies are
:class:`AsymmetricLstmPolicy` (sb3-contrib ``RecurrentPPO``, a separate critic LSTM) and
:class:`AsymmetricMlpPolicy` (``PPO``).  A training config asks for it with
``privileged: true`` in its ``project`` mapping (:mod:`agents.rl.train_config`; RL Zoo,
which reads no ``project`` keys, trains the symmetric policy from the same file).
"""

from __future__ import annotations

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from sb3_contrib.common.recurrent.policies import RecurrentActorCriticPolicy

__all__ = ["ActorMask", "AsymmetricLstmPolicy", "AsymmetricMlpPolicy", "POLICIES",
           "policy_class", "privileged_space"]


class ActorMask(BaseFeaturesExtractor):
    """The flat observation with every entry from ``actor_dims`` on multiplied by 0
    (the actor's features extractor: same size as the critic's, no parameters)."""

    def __init__(self, observation_space: spaces.Box, actor_dims: int):
        n = int(np.prod(observation_space.shape))
        super().__init__(observation_space, n)
        if not 0 < int(actor_dims) < n:
            raise ValueError(f"actor_dims must be in [1, {n - 1}] (the observation has {n} "
                             f"entries), got {actor_dims!r}")
        mask = th.zeros(n)
        mask[:int(actor_dims)] = 1.0
        self.register_buffer("mask", mask)

    def forward(self, observations: th.Tensor) -> th.Tensor:
        return th.flatten(observations, start_dim=1) * self.mask


class _Asymmetric:
    """The mixin: separate features extractors, the actor's replaced by
    :class:`ActorMask` (it has no parameters, so the optimiser built by the base class
    is unchanged)."""

    def _asymmetric_init(self, actor_dims: int) -> None:
        self.actor_dims = int(actor_dims)
        self.pi_features_extractor = ActorMask(self.observation_space, self.actor_dims)

    def _get_constructor_parameters(self) -> dict:
        data = super()._get_constructor_parameters()
        data.update(actor_dims=self.actor_dims, share_features_extractor=False)
        return data


class AsymmetricLstmPolicy(_Asymmetric, RecurrentActorCriticPolicy):
    """sb3-contrib's ``MlpLstmPolicy`` whose actor (features, LSTM, network) sees only
    the first ``actor_dims`` observation entries and whose critic (its own LSTM) sees
    all of them."""

    def __init__(self, *args, actor_dims: int, share_features_extractor: bool = False,
                 **kwargs):
        if share_features_extractor:
            raise ValueError("an asymmetric policy cannot share its features extractor")
        kwargs.setdefault("enable_critic_lstm", True)
        super().__init__(*args, share_features_extractor=False, **kwargs)
        self._asymmetric_init(actor_dims)


class AsymmetricMlpPolicy(_Asymmetric, ActorCriticPolicy):
    """SB3's ``MlpPolicy`` with the actor on the first ``actor_dims`` entries only."""

    def __init__(self, *args, actor_dims: int, share_features_extractor: bool = False,
                 **kwargs):
        if share_features_extractor:
            raise ValueError("an asymmetric policy cannot share its features extractor")
        super().__init__(*args, share_features_extractor=False, **kwargs)
        self._asymmetric_init(actor_dims)


#: the config's policy name -> its asymmetric class
POLICIES = {"MlpLstmPolicy": AsymmetricLstmPolicy, "MlpPolicy": AsymmetricMlpPolicy}


def policy_class(policy: str, algo: str):
    """The asymmetric class standing for ``policy`` (``MlpLstmPolicy`` of
    ``recurrent_ppo``, ``MlpPolicy`` of ``ppo``); ``ValueError`` otherwise (the
    off-policy algorithms' critics take actions too: not built here)."""
    ok = {"recurrent_ppo": "MlpLstmPolicy", "ppo": "MlpPolicy"}
    if ok.get(algo) != policy:
        raise ValueError(f"privileged: an asymmetric critic is built for recurrent_ppo "
                         f"(MlpLstmPolicy) and ppo (MlpPolicy), not {algo} ({policy})")
    return POLICIES[policy]


def privileged_space(measured: spaces.Box, exact: spaces.Box) -> spaces.Box:
    """The Box of ``[measured, exact]`` (the measured entries first)."""
    return spaces.Box(np.concatenate([measured.low, exact.low]).astype(np.float32),
                      np.concatenate([measured.high, exact.high]).astype(np.float32),
                      dtype=np.float32)
