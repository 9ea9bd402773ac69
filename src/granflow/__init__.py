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
from .simulation import Observer, Progress, Simulation
from .state import State
from .triggers import After, And, Before, EveryCollisions, Not, Or, Periodic, Trigger

__all__ = [
    "After",
    "And",
    "Before",
    "Config",
    "ConfigError",
    "EveryCollisions",
    "GranflowError",
    "Not",
    "Observer",
    "Or",
    "Periodic",
    "Progress",
    "RunawayFlow",
    "Simulation",
    "SimulationError",
    "State",
    "Trigger",
    "errors",
]
__version__ = "0.1.0"
