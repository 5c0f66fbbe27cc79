"""Controllers for ``DrillString-v0``: one small interface, classical baselines and
the Stable-Baselines3 glue.  Agents see only the environment (and, for model-based
design, the linearised model in :mod:`drill_env.analysis.linear`)."""

from .controllers.base import SURFACE_SIGNALS, Controller, Measurements
from .controllers.runner import EpisodeResult, run_episode

__all__ = ["Controller", "Measurements", "SURFACE_SIGNALS", "EpisodeResult", "run_episode"]
