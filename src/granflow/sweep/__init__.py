"""Parameter sweeps: a base config and axes whose product is run on local processes or a
Dask cluster, one directory per run named by the hash of its config, gathered into one
xarray Dataset.

>>> from granflow.sweep import Sweep
>>> s = Sweep({"run": {"collisions": 2000}}, {"system.angle": [20, 30], "seed": [1, 2]})
>>> s
Sweep(system.angle[2], seed[2]: 4 runs)

``s.run("out")`` runs it (``executor="dask"`` for a Dask ``LocalCluster``, or a scheduler
address ``"tcp://HOST:PORT"``) and ``gather("out")`` returns the dataset it writes to
``out/sweep.nc``. See :mod:`granflow.sweep.spec` for the sweep file,
:mod:`granflow.sweep.execute` for the output directory and :mod:`granflow.sweep.gather` for
the dataset.
"""

from .execute import SweepProgress, SweepResult, run_sweep
from .gather import gather, open_sweep
from .layout import run_status
from .spec import Axis, Sweep, SweepError, SweepPoint

__all__ = [
    "Axis",
    "Sweep",
    "SweepError",
    "SweepPoint",
    "SweepProgress",
    "SweepResult",
    "gather",
    "open_sweep",
    "run_status",
    "run_sweep",
]
