"""drill_env: a drill-string vibration environment and benchmark.

The physics core (:mod:`drill_env.sim.params`, :mod:`drill_env.sim.bitrock`,
:mod:`drill_env.sim.bottomhole`, :mod:`drill_env.sim.dynamics`, :mod:`drill_env.sim.simulator`,
:mod:`drill_env.sim.metrics`) knows nothing of Gymnasium.
"""

from ._support.kernel_cache import configure as _configure_kernel_cache

_configure_kernel_cache()  # before any kernel is decorated (drill_env._support.kernel_cache)

from .sim.params import RigParams  # noqa: E402
from .sim.simulator import (DEFAULT_DT, DEFAULT_TOL, RPM, Inputs, OperatingPoint, Recording,
                            Scenario, SimState, SimulationDiverged, Simulator, equilibrium_state,
                            operating_point, steady_start, summarize)

__version__ = "0.1.0"

__all__ = ["RigParams", "Scenario", "Simulator", "Inputs", "Recording", "SimState",
           "SimulationDiverged", "OperatingPoint", "operating_point", "equilibrium_state",
           "steady_start", "summarize", "DEFAULT_DT", "DEFAULT_TOL", "RPM", "__version__"]

from .envs.drill_string import DrillStringEnv  # noqa: E402
from .envs.vector import DrillStringVectorEnv  # noqa: E402

__all__ += ["DrillStringEnv", "DrillStringVectorEnv"]

from .envs import registration as _registration  # noqa: F401,E402
