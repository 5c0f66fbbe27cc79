"""drill_env: a drill-string vibration environment and benchmark.

The physics core (:mod:`drill_env.params`, :mod:`drill_env.bitrock`,
:mod:`drill_env.profile`, :mod:`drill_env.dynamics`, :mod:`drill_env.simulator`,
:mod:`drill_env.metrics`) knows nothing of Gymnasium.
"""

from .kernel_cache import configure as _configure_kernel_cache

_configure_kernel_cache()  # before any kernel is decorated (drill_env.kernel_cache)

from .params import RigParams  # noqa: E402
from .simulator import (DEFAULT_DT, DEFAULT_TOL, RPM, Inputs, OperatingPoint, Recording,
                        Scenario, SimState, SimulationDiverged, Simulator, equilibrium_state,
                        operating_point, steady_start, summarize)

__version__ = "0.1.0"

__all__ = ["RigParams", "Scenario", "Simulator", "Inputs", "Recording", "SimState",
           "SimulationDiverged", "OperatingPoint", "operating_point", "equilibrium_state",
           "steady_start", "summarize", "DEFAULT_DT", "DEFAULT_TOL", "RPM", "__version__"]

from .env import DrillStringEnv  # noqa: E402
from .vector_env import DrillStringVectorEnv  # noqa: E402

__all__ += ["DrillStringEnv", "DrillStringVectorEnv"]

from . import registration as _registration  # noqa: F401,E402
