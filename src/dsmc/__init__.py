"""dsmc: thermostatted homogeneous DSMC of the HCS with tracer test particles (paper, App. B).

The gas is the exact N-particle Markov-jump (Kac) process of the homogeneous
Boltzmann equation for inelastic hard spheres (or, ``dimension=2``, hard disks);
tracers are test particles whose collisions have exact times and whose positions
follow the exact HCS free flights.  See :mod:`dsmc.simulation` for the model and the units.

Modules: :mod:`dsmc.parameters` (:class:`DSMCParameters`, :func:`memory_estimate`),
:mod:`dsmc.simulation` (the state, :class:`DSMCSimulation`, :func:`simulate`: one
replica), :mod:`dsmc.point` (one parameter point as replicas: its parameters, the
replica task, the summary), ``dsmc._kernels`` (the Numba kernels).

>>> from dsmc import DSMCParameters, simulate
>>> p = DSMCParameters(alpha=0.8, alpha0=0.8, gas_particles=2000, tracers=200, max_lag=8,
...                    msd_max_collisions=16)
>>> acc, scalars = simulate(p, seed=1, tracer_collisions=20000)
"""

from .parameters import DSMCParameters, memory_estimate
from .simulation import (UNITS, DSMCSimulation, DSMCState, compile_kernels, expected_collisions,
                         initial_state, maxwell_frequency, simulate, units)
from .point import ReplicaTask, default_max_lag, point_parameters, summarise

__all__ = ["DSMCParameters", "DSMCState", "DSMCSimulation", "simulate", "initial_state", "UNITS",
           "expected_collisions", "compile_kernels", "memory_estimate", "ReplicaTask",
           "point_parameters", "summarise", "default_max_lag", "units", "maxwell_frequency"]
