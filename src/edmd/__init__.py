"""Event-driven molecular dynamics of inelastic hard spheres in the HCS (issue 5).

A periodic box of gas spheres and tracers, integrated exactly event by event
(Numba; cell lists; one event per particle in a calendar queue), with
velocities rescaled now and then so the gas keeps cooling in physical time.
Tracer--gas collisions are emitted as :class:`analysis.CollisionEvents` rows
and reduced by :class:`analysis.TracerAccumulator`, exactly as for DSMC.

Public API::

    from edmd import EDMDParameters, simulate, EDMDSimulation
    params = EDMDParameters(alpha=0.8, alpha0=0.8, particles=4000, density=0.01,
                            tracer_collisions=10**5)
    acc, scalars = simulate(params, seed=1)          # one replica

    from hcs_tracer.points import edmd_point               # replicas in parallel processes
    summary = edmd_point(params, replicas=10, seed=1)       # the `hcs-tracer edmd --json` dict
"""

from .simulation import (ClusteringWarning, EDMDParameters, EDMDSimulation,
                         EDMDState, InelasticCollapseError, OverlapError, UNITS, box_length,
                         carnahan_starling_chi, compile_kernels, default_cell_size,
                         expected_collisions, simulate)
from .replicas import EDMDTask, default_max_lag, summarise, theory_record

__all__ = ["EDMDParameters", "EDMDSimulation", "EDMDState", "simulate", "expected_collisions",
           "compile_kernels", "EDMDTask", "summarise", "theory_record", "default_max_lag",
           "default_cell_size", "box_length",
           "carnahan_starling_chi", "ClusteringWarning", "InelasticCollapseError",
           "OverlapError", "UNITS"]
