"""The tests' local Ray instance.

Ray starts its worker processes at niceness 15 (its ``worker_niceness``), so that the
driver stays responsive.  Under pytest-xdist the other test worker runs at niceness 0
beside them, and on a 2-core machine a Ray worker then gets about a tenth of a core:
importing ``drill_env`` in it took 49 s instead of 1.8 s, and one env test 86 s.  The
tests start their local instance with the workers at the driver's priority; what they
check does not depend on it.
"""

from __future__ import annotations


def init_local_ray(ray, num_cpus: int) -> None:
    """``ray.init`` of a local instance of ``num_cpus`` CPUs for a test module."""
    ray.init(num_cpus=num_cpus, include_dashboard=False, log_to_driver=False,
             _system_config={"worker_niceness": 0})
