"""granflow against EDMD (Smallenburg 2022), side by side: elastic hard spheres in a periodic
cube at volume fraction 0.45, one core pinned, the two programs run alternately.

EDMD (https://github.com/FSmallenburg/EDMD; J. Chem. Phys. 157, 224102 (2022)) is built from
its sources here with its own Makefile (gcc -Ofast -funroll-loops -march=native). Its
parameters are globals in the .c file, so this script copies the ``Single`` variant (its
fastest) to a scratch directory, sets them (an FCC start of ``4 n^3`` spheres at the
packing fraction, no thermostat: plain NVE, no snapshots) and builds it. Its rate is its
collision count over the process's CPU time (start-up included: well under a second).

granflow runs the same system size (a ``k^3`` simple-cubic start with about as many
spheres), equilibrates for ``--warmup`` collisions per sphere (compilation and start-up
left out) and reports collisions per second of its event loop (``Simulation.loop_seconds``).

Usage::

    python benchmarks/peers.py --edmd /path/to/EDMD --n 97556 --pairs 3 --cpu 1

Prints one line per run and the medians. Figures belong in ``docs/performance.md`` with
the machine and the date.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

PHI = 0.45

GRANFLOW = r"""
import json, sys, time
from granflow import Config, Simulation
k, phi, warm, meas = int(sys.argv[1]), float(sys.argv[2]), float(sys.argv[3]), float(sys.argv[4])
lists = {"auto": None, "lists": True, "cells": False}[sys.argv[5]]
cfg = Config(
    system={"kind": "box", "dimensions": 3, "solid_fraction": phi},
    initial={"rows": k, "columns": k, "velocity": 1.0, "spin": 0.0},
    collisions={"restitution": 1.0, "tangential_restitution": -1.0},
    engine={"v_min": 0.0, "neighbour_lists": lists},
)
sim = Simulation(cfg)
n = sim.state.n
sim.run(collisions=int(warm * n / 2))
c0, s0 = sim.collisions, sim.loop_seconds
sim.run(collisions=int(meas * n / 2))
c, s = sim.collisions - c0, sim.loop_seconds - s0
print(json.dumps({"n": n, "collisions": c, "seconds": s, "rate": c / s}))
"""


def build_edmd(src: Path, n: int, phi: float, maxtime: float, work: Path) -> Path:
    """Copy EDMD's Single variant to ``work``, set its globals and build it."""
    d = work / "Single"
    shutil.copytree(src / "Single", d)
    c = d / "mdSingle.c"
    text = c.read_text()
    sets = {
        r"double maxtime = [^;]*;": f"double maxtime = {maxtime};",
        r"int makesnapshots = [^;]*;": "int makesnapshots = 0;",
        r"int initialconfig = [^;]*;": "int initialconfig = 1;",
        r"double packfrac = [^;]*;": f"double packfrac = {phi};",
        r"int N = [^;]*;": f"int N = {n};",
        r"double writeinterval = [^;]*;": f"double writeinterval = {maxtime / 4};",
        r"const int usethermostat = [^;]*;": "const int usethermostat = 0;",
    }
    for pat, new in sets.items():
        text, k = re.subn(pat, new, text, count=1)
        if k != 1:
            raise SystemExit(f"EDMD source: no '{pat}' to set (has the code changed?)")
    c.write_text(text)
    subprocess.run(["make", "-s"], cwd=d, check=True)
    return d / "md"


def cpu_of(cmd: list[str], cwd: Path, cpu: int | None) -> tuple[str, float]:
    """Run ``cmd`` (pinned), return its stdout and its CPU seconds (user + sys)."""
    if cpu is not None:
        cmd = ["taskset", "-c", str(cpu), *cmd]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    out = subprocess.run(cmd, cwd=cwd, check=True, capture_output=True, text=True).stdout
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu_s = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return out, cpu_s


def run_edmd(binary: Path, cpu: int | None) -> dict:
    out, cpu_s = cpu_of([str(binary)], binary.parent, cpu)
    counts = re.findall(r"Collisions: (\d+)", out)
    if not counts:
        raise SystemExit(f"EDMD printed no collision count:\n{out[-2000:]}")
    c = int(counts[-1])
    return {"collisions": c, "seconds": cpu_s, "rate": c / cpu_s}


def run_granflow(
    src: Path | None, k: int, warm: float, meas: float, cpu: int | None, predict: str = "auto"
) -> dict:
    env = dict(os.environ)
    if src is not None:
        env["PYTHONPATH"] = str(src)
    cmd = [sys.executable, "-c", GRANFLOW, str(k), str(PHI), str(warm), str(meas), predict]
    if cpu is not None:
        cmd = ["taskset", "-c", str(cpu), *cmd]
    out = subprocess.run(cmd, check=True, capture_output=True, text=True, env=env).stdout
    return json.loads(out.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--edmd", type=Path, required=True, help="EDMD's source tree")
    ap.add_argument("--src", type=Path, default=None, help="granflow's src directory")
    ap.add_argument("--n", type=int, default=97_556, help="EDMD's N (4 n^3)")
    ap.add_argument("--maxtime", type=float, default=4.0, help="EDMD's simulated time")
    ap.add_argument("--warmup", type=float, default=20.0, help="granflow: collisions/sphere")
    ap.add_argument("--measure", type=float, default=40.0, help="granflow: collisions/sphere")
    ap.add_argument("--pairs", type=int, default=3)
    ap.add_argument("--cpu", type=int, default=None, help="pin to this core (taskset)")
    ap.add_argument(
        "--predict",
        choices=("auto", "lists", "cells"),
        default="auto",
        help="granflow: neighbour lists, the cell grid, or its default",
    )
    a = ap.parse_args()
    k = round(a.n ** (1 / 3))
    with tempfile.TemporaryDirectory() as tmp:
        binary = build_edmd(a.edmd, a.n, PHI, a.maxtime, Path(tmp))
        run_granflow(a.src, 6, 1.0, 1.0, a.cpu, a.predict)  # compile (or load) first
        rates: dict[str, list[float]] = {"granflow": [], "EDMD": []}
        for p in range(a.pairs):
            g = run_granflow(a.src, k, a.warmup, a.measure, a.cpu, a.predict)
            e = run_edmd(binary, a.cpu)
            rates["granflow"].append(g["rate"])
            rates["EDMD"].append(e["rate"])
            print(
                f"pair {p + 1}: granflow N={g['n']} {g['rate'] / 1e6:.3f} M coll/s "
                f"({g['collisions']:,d} in {g['seconds']:.1f} s); EDMD N={a.n} "
                f"{e['rate'] / 1e6:.3f} M coll/CPU-s ({e['collisions']:,d} in "
                f"{e['seconds']:.1f} s); ratio {g['rate'] / e['rate']:.2f}",
                flush=True,
            )
    gm, em = statistics.median(rates["granflow"]), statistics.median(rates["EDMD"])
    print(f"phi={PHI}: granflow {gm / 1e6:.3f}, EDMD {em / 1e6:.3f} M/s; ratio {gm / em:.2f}")


if __name__ == "__main__":
    main()
