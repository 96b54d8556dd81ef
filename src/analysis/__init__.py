"""analysis: the shared yardstick of DSMC and EDMD.

Both simulators hand chunks of tracer collision events
(:class:`CollisionEvents`) to a :class:`TracerAccumulator`; independent
replicas are combined, with jackknife error bars, by :class:`ReplicaEnsemble`.
"""

from analysis.events import CollisionEvents
from analysis.accumulator import (TracerAccumulator, check_msd_times, default_bins,
                                  equilibration_collisions, log_collision_grid, log_time_grid,
                                  msd_times_record)
from analysis.ensemble import ReplicaEnsemble, ReplicaResult
from analysis.estimators import ESTIMATORS, finite_msd_from_c

__all__ = ["CollisionEvents", "TracerAccumulator", "ReplicaEnsemble", "ReplicaResult",
           "ESTIMATORS", "finite_msd_from_c", "log_collision_grid", "log_time_grid", "default_bins",
           "equilibration_collisions", "check_msd_times",
           "msd_times_record"]
