"""The runs of Campbell & Brennen (1985), Figs. 2-11 (``docs/model.md``, "The paper's
cases"), plus the checks the reproduction adds (eps_w, the period L at 2 L and 4 L, L = 10.5 R
where L = 10 R jams).

Every run is one granflow config, written to ``examples/campbell1985/<case>.s<seed>.toml``
(:func:`write_examples`); the reproduction reads those files when they exist (a source
checkout) and otherwise builds the same configs from :data:`CASES`. The run protocol is part
of the config (see :mod:`granflow.reproduce.running`):

* steady cases: ``measure.until_steady = true``, ``run.collisions`` = warm-up budget +
  2,000,000 (``measure.average_collisions``, 100 x the paper's 20,000). The warm-up budget is
  5e6 collisions for 40 disks, scaled with the number of disks (at least 1e6); the warm-up
  lasts at least half of it (the 30 deg base case becomes steady after 2-3e6 collisions).
* transient cases (the 40 deg flows, which granflow finds never become steady):
  ``measure.until_steady = false``; each run lasts the paper's run length (200,000 collisions
  for 40 disks, scaled with the number of disks) or ``run.time`` = 150 sqrt(R/g), whichever
  comes first, and averages its last 10 % (the paper averaged up to 20,000 collisions at the
  end of runs of up to 200,000); ten seeds make 10 x the paper's statistics. The 10x4 run
  ends on collisions (~140 sqrt(R/g)); the thin 5x4 and 4x4 flows dilute into a saltating
  gas where collisions become rare, and end on time.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ...config import Config

__all__ = [
    "Case",
    "CASES",
    "case",
    "run_configs",
    "write_examples",
    "examples_dir",
    "AVERAGE",
    "paper_config",
]

AVERAGE = 2_000_000  #: collisions averaged by a steady case (issue 5: >= 2e6)
WARMUP_PER_40 = 5_000_000  #: warm-up budget for 40 disks
PAPER_RUN_PER_40 = 200_000  #: the paper's longest run, 40 disks (Section 2)
#: simulated time of a transient run: the 10x4 40 deg flow needs ~140 sqrt(R/g) for the
#: paper's 200,000 collisions; the thin 40 deg flows (5x4, 4x4) dilute into a saltating gas
#: in which collisions become rare, so they stop at this time, before their collisions
PAPER_RUN_TIME = 150.0

_BASE: dict[str, Any] = {
    "system": {"kind": "chute", "angle": 30.0, "length": 10.0},
    "initial": {"rows": 10, "columns": 4},
    "particles": {"radius": 1.0, "mass": 1.0, "inertia_factor": 0.5},
    "collisions": {"restitution": 0.6, "tangential_restitution": 0.0},
    "walls": {"bottom": {"closure": "A", "restitution": 0.8}},
    "measure": {"strip_width": 0.5, "sample_interval": 0.05},
    "output": {"checkpoint": False},
}


@dataclass(frozen=True)
class Case:
    """One simulated case: a name, what it is, the config overrides, the seeds, and the
    protocol (``steady`` or ``transient``)."""

    name: str
    title: str
    overrides: dict[str, Any]
    seeds: tuple[int, ...] = (1, 2, 3)
    protocol: str = "steady"
    note: str = ""
    figures: tuple[str, ...] = field(default=())

    @property
    def n_particles(self) -> int:
        ini = {**_BASE["initial"], **self.overrides.get("initial", {})}
        return int(ini["rows"]) * int(ini["columns"])

    def data(self, seed: int) -> dict[str, Any]:
        """The run's config as a plain dict: only the fields the reproduction sets (the rest
        are granflow's defaults)."""
        n = self.n_particles
        if self.protocol == "steady":
            warm = max(1_000_000, WARMUP_PER_40 * n // 40)
            avg = AVERAGE
            if self.overrides.get("_long"):
                warm, avg = self.overrides["_long"]
        else:
            total = PAPER_RUN_PER_40 * n // 40
            avg = total // 10
            warm = total - avg
        data = _merge(_BASE, {k: v for k, v in self.overrides.items() if not k.startswith("_")})
        data = {"seed": seed, **data}
        data["run"] = {"collisions": warm + avg}
        if self.protocol == "transient":
            data["run"]["time"] = PAPER_RUN_TIME
        data["measure"] = {
            **data["measure"],
            "until_steady": self.protocol == "steady",
            "average_collisions": avg,
        }
        return data

    def config(self, seed: int, scale: float = 1.0) -> Config:
        """The config of seed ``seed``; ``scale`` < 1 shortens the run (``--quick``), keeping
        the protocol."""
        return Config.model_validate(scaled(self.data(seed), scale))

    def label(self) -> str:
        return f"{self.name} ({self.title})"


def _merge(a: dict[str, Any], b: dict[str, Any]) -> dict[str, Any]:
    out = {k: (dict(v) if isinstance(v, dict) else v) for k, v in a.items()}
    for k, v in b.items():
        out[k] = _merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def _a(angle: float, **kw: Any) -> dict[str, Any]:
    d: dict[str, Any] = {"system": {"angle": angle}}
    for k, v in kw.items():
        d[k] = v
    return d


_SEEDS10 = tuple(range(1, 11))

#: every case of the reproduction, in report order
CASES: tuple[Case, ...] = (
    Case(
        "a30",
        "10x4, Type A, 30 deg, eps_p 0.6, eps_w 0.8, L = 10 R",
        _a(30.0),
        figures=("2", "3", "4", "5", "7", "8"),
        note="the paper's base case (Fig. 3)",
    ),
    Case("a20", "10x4, Type A, 20 deg, L = 10 R", _a(20.0), figures=("2", "5", "6")),
    Case(
        "a20_L10.5",
        "10x4, Type A, 20 deg, L = 10.5 R",
        {"system": {"angle": 20.0, "length": 10.5}},
        figures=("2", "5", "6"),
        note="L = 10 R holds exactly five diameters and the 20 deg flow crystallizes into "
        "rows spanning the period; the paper's L/R is 'about 10'",
    ),
    Case(
        "a40",
        "10x4, Type A, 40 deg (paper's run length)",
        _a(40.0),
        seeds=_SEEDS10,
        protocol="transient",
        figures=("2", "5"),
    ),
    Case(
        "a40_long",
        "10x4, Type A, 40 deg, run until steady (capped at 500,000 collisions)",
        {**_a(40.0), "_long": (300_000, 200_000)},
        seeds=(1,),
        note="shows that the 40 deg flow keeps accelerating",
    ),
    Case(
        "a30_ep0.4",
        "10x4, Type A, 30 deg, eps_p 0.4",
        _a(30.0, collisions={"restitution": 0.4}),
        figures=("4", "7"),
    ),
    Case(
        "a30_ep0.8",
        "10x4, Type A, 30 deg, eps_p 0.8",
        _a(30.0, collisions={"restitution": 0.8}),
        figures=("4", "7"),
    ),
    Case(
        "a30_ew0.6",
        "10x4, Type A, 30 deg, eps_w 0.6",
        _a(30.0, walls={"bottom": {"restitution": 0.6}}),
    ),
    Case(
        "a30_ew1.0",
        "10x4, Type A, 30 deg, eps_w 1.0",
        _a(30.0, walls={"bottom": {"restitution": 1.0}}),
    ),
    Case("a30_5x4", "5x4, Type A, 30 deg", _a(30.0, initial={"rows": 5}), figures=("4", "8")),
    Case("a30_13x4", "13x4, Type A, 30 deg", _a(30.0, initial={"rows": 13}), figures=("4", "8")),
    Case(
        "a40_5x4",
        "5x4, Type A, 40 deg (paper's run length)",
        _a(40.0, initial={"rows": 5}),
        seeds=_SEEDS10,
        protocol="transient",
        figures=("9",),
    ),
    Case(
        "b40_5x4",
        "5x4, Type B, 40 deg (paper's run length)",
        _a(40.0, initial={"rows": 5}, walls={"bottom": {"closure": "B"}}),
        seeds=_SEEDS10,
        protocol="transient",
        figures=("9",),
    ),
    Case(
        "a40_4x4",
        "4x4, Type A, 40 deg (paper's run length)",
        _a(40.0, initial={"rows": 4}),
        seeds=_SEEDS10,
        protocol="transient",
        figures=("10",),
    ),
    Case(
        "b30",
        "10x4, Type B, 30 deg, L = 10 R",
        _a(30.0, walls={"bottom": {"closure": "B"}}),
        figures=("11",),
    ),
    Case(
        "b30_L10.5",
        "10x4, Type B, 30 deg, L = 10.5 R",
        {"system": {"angle": 30.0, "length": 10.5}, "walls": {"bottom": {"closure": "B"}}},
        figures=("11",),
        note="L = 10 R jams with the no-slip Type B wall",
    ),
    Case(
        "a30_2L",
        "10x8, Type A, 30 deg, L = 20 R (2 L)",
        {"system": {"angle": 30.0, "length": 20.0}, "initial": {"columns": 8}},
    ),
    Case(
        "a30_4L",
        "10x16, Type A, 30 deg, L = 40 R (4 L)",
        {"system": {"angle": 30.0, "length": 40.0}, "initial": {"columns": 16}},
    ),
)

_BY_NAME = {c.name: c for c in CASES}

#: Fig. 4's shear-flow points (granflow.measure.rheology.fig4_chi_points, one task each): simple
#: shear (Lees-Edwards) at these solid fractions and wall-bounded Couette cells with Type A
#: and Type B walls, the paper's eps_p = 0.6 (eps_w = 0.8)
CHI_TASKS: tuple[tuple[str, float | str], ...] = (
    ("shear", 0.2),
    ("shear", 0.3),
    ("shear", 0.4),
    ("shear", 0.5),
    ("shear", 0.6),
    ("shear", 0.7),
    ("couette", "A"),
    ("couette", "B"),
)
CHI_TRANSIENT = 100_000  #: collisions before averaging, each shear/Couette run
CHI_AVERAGE = 500_000  #: collisions averaged (25 x the 20,000 the paper's Couette runs needed)


def chi_task_name(kind: str, value: float | str) -> str:
    return f"chi_{kind}_{value}"


def chi_tasks(scale: float = 1.0) -> list[tuple[str, str, float | str, int, int]]:
    """``(name, kind, value, transient, collisions)`` of Fig. 4's shear-flow runs."""
    tr = max(2000, int(CHI_TRANSIENT * scale))
    av = max(2000, int(CHI_AVERAGE * scale))
    return [(chi_task_name(k, v), k, v, tr, av) for k, v in CHI_TASKS]


def case(name: str) -> Case:
    return _BY_NAME[name]


def paper_config(name: str, seed: int = 1) -> Config:
    """The full-length config of one run."""
    return case(name).config(seed)


def run_name(c: Case, seed: int) -> str:
    return f"{c.name}.s{seed}"


def examples_dir() -> Path | None:
    """``examples/campbell1985`` of the source checkout this module runs from, if any."""
    here = Path(__file__).resolve()
    for p in here.parents:
        d = p / "examples" / "campbell1985"
        if d.is_dir() and (p / "pyproject.toml").is_file():
            return d
    return None


def toml_text(c: Case, seed: int, data: dict[str, Any] | None = None) -> str:
    """The TOML file of run ``seed`` of ``c`` (``data``: its config dict, default
    :meth:`Case.data`), with a comment header saying what it is."""
    import tomli_w

    data = data if data is not None else c.data(seed)
    head = [f"# Campbell & Brennen (1985) reproduction: run {run_name(c, seed)}", f"# {c.title}"]
    if c.figures:
        head.append(f"# figures: {', '.join(c.figures)}")
    if c.note:
        head.append(f"# note: {c.note}")
    head.append(
        f"# protocol: {c.protocol} (see granflow.reproduce.running); "
        "`granflow reproduce campbell1985` runs every file here"
    )
    return "\n".join(head) + "\n" + tomli_w.dumps(data)


def write_examples(directory: str | Path) -> list[Path]:
    """Write one TOML per run of :data:`CASES` to ``directory`` (and nothing else)."""
    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    paths = []
    for c in CASES:
        for s in c.seeds:
            p = d / f"{run_name(c, s)}.toml"
            p.write_text(toml_text(c, s))
            paths.append(p)
    return paths


def run_configs(
    scale: float = 1.0, seeds: int | None = None, source: Path | None = None
) -> list[tuple[Case, int, str]]:
    """``(case, seed, toml)`` of every run: the TOML text to run (validated).

    ``seeds`` keeps the first few seeds of every case; ``source`` (default
    :func:`examples_dir`) is a directory of TOML files to read the configs from (a missing
    file falls back to :data:`CASES`); ``scale`` < 1 shortens every run (see
    :func:`scaled`)."""
    import tomllib

    src = source if source is not None else examples_dir()
    out = []
    for c in CASES:
        for s in c.seeds[: seeds if seeds else None]:
            f = src / f"{run_name(c, s)}.toml" if src is not None else None
            data = tomllib.loads(f.read_text()) if f is not None and f.is_file() else c.data(s)
            data = scaled(data, scale)
            Config.model_validate(data)  # fail early, naming the field
            out.append((c, s, toml_text(c, s, data)))
    return out


def scaled(data: dict[str, Any], scale: float) -> dict[str, Any]:
    """``data`` with its warm-up and averaging collisions multiplied by ``scale`` (at least
    2,000 each)."""
    if scale == 1.0:
        return data
    data = _merge(data, {})
    cap = int(data.get("run", {}).get("collisions") or 2_000_000)
    avg = int(data.get("measure", {}).get("average_collisions") or cap)
    warm = cap - avg
    warm, avg = max(2000, int(warm * scale)), max(2000, int(avg * scale))
    data.setdefault("run", {})["collisions"] = warm + avg
    data.setdefault("measure", {})["average_collisions"] = avg
    if data["run"].get("time"):
        data["run"]["time"] = max(10.0, float(data["run"]["time"]) * scale)
    return data
