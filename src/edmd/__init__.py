"""Event-driven molecular dynamics of inelastic hard spheres in the homogeneous cooling state.

Hard spheres in a periodic cube, or (``EDMDParameters(dimension=2)``) hard disks in a
periodic square.

A periodic box of gas spheres, integrated exactly event by event (Numba; cell
lists; one event per particle in a calendar queue), with velocities rescaled
now and then so the gas keeps cooling in physical time.  Tracers are test
particles that the gas does not feel (``tracer_model="test"``, the default for
a tracer unlike the gas) or real spheres of the box (``"real"``).
Tracer--gas collisions are emitted as :class:`analysis.CollisionEvents` rows
and reduced by :class:`analysis.TracerAccumulator`, exactly as for DSMC.

Public API::

    from edmd import EDMDParameters, simulate, EDMDSimulation
    params = EDMDParameters(alpha=0.8, alpha0=0.8, mass_ratio=2.0, gas_particles=4000,
                            density=0.01, tracers=4000, tracer_collisions=10**5)
    acc, scalars = simulate(params, seed=1)          # one replica

    from hcs_tracer.points import edmd_point               # replicas in parallel processes
    summary = edmd_point(params, replicas=10, seed=1)       # the `hcs-tracer edmd --json` dict
"""

from .parameters import (TRACER_MODELS, EDMDParameters, box_length, carnahan_starling_chi,
                         contact_value, default_cell_size, henderson_chi, memory_estimate)
from .point import EDMDTask, default_max_lag, point_parameters, summarise, theory_record
from .simulation import (DISK_UNITS, UNITS, ClusteringWarning, EDMDSimulation, EDMDState,
                         InelasticCollapseError, OverlapError, compile_kernels,
                         expected_collisions, simulate, units)

__all__ = ["EDMDParameters", "TRACER_MODELS", "memory_estimate",
           "EDMDSimulation", "EDMDState", "simulate", "expected_collisions", "compile_kernels",
           "EDMDTask", "summarise", "theory_record", "default_max_lag", "point_parameters",
           "default_cell_size",
           "box_length", "carnahan_starling_chi", "henderson_chi", "contact_value",
           "ClusteringWarning", "InelasticCollapseError", "OverlapError", "UNITS", "DISK_UNITS",
           "units"]
