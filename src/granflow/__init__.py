"""granflow: event-driven simulation of rapid granular flows of inelastic rough disks.

The specification is Campbell & Brennen (1985), "Chute flows of granular material: some
computer simulations", J. Appl. Mech. 52, 172. Units: R, m, sqrt(gR), sqrt(R/g).

>>> import granflow
>>> sim = granflow.Simulation(granflow.Config())
>>> sim.run(collisions=1000)
>>> sim.counters["collisions"]
1000
"""

from . import errors
from .config import Config
from .errors import ConfigError, GranflowError, RunawayFlow, SimulationError
from .simulation import EveryCollisions, Periodic, Progress, Simulation
from .state import State

__all__ = [
    "Config",
    "ConfigError",
    "EveryCollisions",
    "GranflowError",
    "Periodic",
    "Progress",
    "RunawayFlow",
    "Simulation",
    "SimulationError",
    "State",
    "errors",
]
__version__ = "0.1.0"
