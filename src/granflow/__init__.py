"""granflow: event-driven simulation of rapid granular flows of inelastic rough disks.

The specification is Campbell & Brennen (1985), "Chute flows of granular material: some
computer simulations", J. Appl. Mech. 52, 172. Units: R, m, sqrt(gR), sqrt(R/g).

>>> import granflow
>>> sim = granflow.Simulation(granflow.Config())
>>> sim.run(collisions=1000)
>>> sim.counters["collisions"]
1000
"""

from .config import Config, ConfigError
from .simulation import (
    EveryCollisions,
    Periodic,
    Progress,
    RunawayFlow,
    Simulation,
    SimulationError,
)
from .state import State

__all__ = [
    "Config",
    "ConfigError",
    "EveryCollisions",
    "Periodic",
    "Progress",
    "RunawayFlow",
    "Simulation",
    "SimulationError",
    "State",
]
__version__ = "0.1.0"
