"""granflow reproduce campbell1985: the cases, the stop-gap profiles, the analysis and an
end-to-end run at a tiny size (CI) and at --quick size (slow)."""

from __future__ import annotations

import json
import math
import re
import tomllib
from pathlib import Path

import numpy as np
import pytest

from granflow import Config
from granflow.reproduce.campbell1985 import cases as C
from granflow.reproduce.campbell1985.analysis import metrics
from granflow.reproduce.campbell1985.findings import FINDINGS
from granflow.reproduce.campbell1985.report import TITLES
from granflow.reproduce.data import Profile, coarsen, combine
from granflow.reproduce.html import simple_markdown
from granflow.reproduce.profiles import StripProfiles, blocking_error
from granflow.reproduce.steady import mser5, trend_verdict

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = ROOT / "examples" / "campbell1985"


# --------------------------------------------------------------------------- cases
def test_examples_are_the_cases():
    """examples/campbell1985 holds exactly one TOML per run of CASES, as generated."""
    want = {f"{C.run_name(c, s)}.toml": C.toml_text(c, s) for c in C.CASES for s in c.seeds}
    have = {p.name: p.read_text() for p in EXAMPLES.glob("*.toml")}
    assert sorted(have) == sorted(want)
    for name, text in have.items():
        assert text == want[name], f"{name} is stale: regenerate with write_examples"
        Config.model_validate(tomllib.loads(text))  # a valid granflow config


def test_cases_cover_the_papers_figures():
    figs = {f for c in C.CASES for f in c.figures}
    assert {"2", "3", "4", "5", "6", "7", "8", "9", "10", "11"} <= figs
    base = C.case("a30").config(1)
    assert (
        base.system.angle,
        base.system.length,
        base.initial.rows,
        base.initial.columns,
        base.collisions.restitution,
        base.walls.bottom.restitution,
        base.walls.bottom.closure,
        base.particles.inertia_factor,
    ) == (30.0, 10.0, 10, 4, 0.6, 0.8, "A", 0.5)
    for c in C.CASES:
        cfg = c.config(c.seeds[0])
        if c.protocol == "steady" and not c.overrides.get("_long"):
            assert cfg.measure.average_collisions >= 2_000_000  # issue 5
            assert cfg.measure.until_steady
        assert len(c.seeds) >= 1
    assert C.case("a30_2L").config(1).system.length == 20.0
    assert C.case("a30_4L").config(1).system.length == 40.0


def test_quick_scaling_keeps_the_protocol():
    full = {(c.name, s): Config.from_toml(t) for c, s, t in C.run_configs(source=EXAMPLES)}
    quick = C.run_configs(scale=0.02, seeds=2, source=EXAMPLES)
    assert len(quick) == sum(min(2, len(c.seeds)) for c in C.CASES)
    for c, s, text in quick:
        q, f = Config.from_toml(text), full[(c.name, s)]
        assert q.run.collisions < f.run.collisions
        assert q.measure.until_steady == f.measure.until_steady
        assert q.system == f.system and q.walls == f.walls and q.initial == f.initial


# --------------------------------------------------------------------------- profiles
def test_strip_profiles_conserve_area_and_overburden():
    rng = np.random.default_rng(3)
    L, n = 10.0, 40
    p = StripProfiles(L, 30.0, 0.5, strip_width=0.5, interval=1.0, max_blocks=8, block_samples=1)
    for _ in range(64):
        pos = np.column_stack([rng.uniform(0, L, n), rng.uniform(1, 30, n)])
        vel = rng.normal(size=(n, 2)) + [5.0, 0.0]
        p.sample(pos, vel, rng.normal(size=n), np.ones(n))
    ds = p.results()
    w = 0.5
    assert float(ds["nu"].sum()) * w * L == pytest.approx(n * math.pi, rel=1e-9)
    # overburden at the floor: cos(alpha) * (area of all disks) / L
    P0 = float(ds["P"][0] + 0.5 * w * math.cos(math.radians(30)) * ds["nu"][0])
    assert P0 == pytest.approx(math.cos(math.radians(30)) * n * math.pi / L, rel=1e-9)
    T = ds["T"].values
    ok = np.isfinite(T) & (ds["n"].values > 0.05)
    assert np.nanmean(T[ok]) == pytest.approx(2.0, rel=0.15)  # unit-variance components
    assert np.mean(np.isfinite(ds["u_err"].values[ok])) > 0.9  # NaN: < 8 blocks saw the strip


def test_blocking_error_of_correlated_series():
    rng = np.random.default_rng(7)
    phi, n = 0.9, 2**15
    x = np.zeros(n)
    e = rng.normal(size=n)
    for i in range(1, n):
        x[i] = phi * x[i - 1] + e[i]
    # exact: var(mean) = sigma^2 / (1 - phi)^2 / n for an AR(1) with unit innovations
    exact = math.sqrt(1.0 / (1 - phi) ** 2 / n)
    est = float(blocking_error(x[:, None])[0])
    assert 0.7 * exact < est < 1.3 * exact


def test_steady_state_tools():
    t = np.linspace(0, 100, 4001)
    rng = np.random.default_rng(0)
    assert trend_verdict(t, 5 + 0.1 * t + rng.normal(size=t.size))["verdict"] == "accelerating"
    assert trend_verdict(t, 50 - 0.2 * t + rng.normal(size=t.size))["verdict"] == "decelerating"
    assert trend_verdict(t, 5 + rng.normal(size=t.size))["verdict"] == "steady"
    ramp = np.r_[np.linspace(0, 10, 500), 10 + rng.normal(size=3500)]
    assert 400 <= mser5(ramp) <= 650


# --------------------------------------------------------------------------- analysis
def _profile(y, **cols) -> Profile:
    data = {k: np.asarray(v, dtype=float) for k, v in cols.items()}
    err = {k: np.full_like(v, 0.01) for k, v in data.items()}
    return Profile(np.asarray(y, dtype=float), data, err, float(y[1] - y[0]))


def test_coarsen_total_variance_and_means():
    y = (np.arange(8) + 0.5) * 0.5
    u = np.array([1.0, 3.0, 2.0, 4.0, 5.0, 5.0, 6.0, 8.0])
    n = np.array([1.0, 3.0, 1.0, 1.0, 2.0, 2.0, 1.0, 1.0])
    Tuu = np.full(8, 0.5)
    p = _profile(
        y,
        nu=n / 4,
        n=n,
        u=u,
        v=np.zeros(8),
        omega=np.zeros(8),
        Tuu=Tuu,
        Tvv=np.zeros(8),
        Trot=np.zeros(8),
        T=Tuu,
        P=np.linspace(2, 0, 8),
    )
    c = coarsen(p, 2.0)
    assert c.y.tolist() == [1.0, 3.0]
    m0 = (n[:4] @ u[:4]) / n[:4].sum()
    assert c["u"][0] == pytest.approx(m0)
    var0 = 0.5 + (n[:4] @ (u[:4] - m0) ** 2) / n[:4].sum()
    assert c["T"][0] == pytest.approx(var0)
    assert c["nu"][1] == pytest.approx((n[4:] / 4).mean())
    assert c["chi"][0] == pytest.approx(c["P"][0] / c["T"][0])


def test_metrics_of_a_paper_like_profile():
    """A profile with 50 % slip, a dense core and a hot floor layer."""
    y = (np.arange(16) + 0.5) * 2.0
    nu = np.array([0.2, 0.5, 0.6, 0.64, 0.64, 0.64, 0.6, 0.5, 0.3, 0.1, 0.02, 0.0, 0, 0, 0, 0])
    u = np.linspace(40, 80, 16)
    T = np.r_[100.0, 40.0, np.full(14, 10.0)]
    p = _profile(
        y,
        nu=nu,
        n=nu / math.pi,
        u=u,
        v=np.zeros(16),
        omega=np.full(16, -20.0),
        T=T,
        Tuu=T / 2,
        Tvv=T / 2,
        P=np.linspace(5, 0, 16),
    )
    m = metrics(p)
    assert m["u_slip"][0] == pytest.approx(40.0)
    assert m["slip_ratio"][0] == pytest.approx(40.0 / u[nu >= 0.05].max())
    assert m["nu_wall"][0] == 0.2 and m["nu_max"][0] == 0.64
    assert m["T_wall"][0] == 100.0


def test_combine_seeds_takes_the_larger_error():
    y = np.arange(4) + 0.5
    a = _profile(y, nu=np.full(4, 0.5), n=np.ones(4), u=np.array([1.0, 2, 3, 4]))
    b = _profile(y, nu=np.full(4, 0.5), n=np.ones(4), u=np.array([3.0, 4, 5, 6]))

    class R:
        def __init__(self, p):
            self.profile = p

    c = combine([R(a), R(b)])
    assert c["u"].tolist() == [2.0, 3.0, 4.0, 5.0]
    assert c.err["u"][0] == pytest.approx(np.std([1.0, 3.0], ddof=1) / math.sqrt(2))


def test_simple_markdown():
    h = simple_markdown("## A *b*\n\n- one\n- two `x<y`\n\n![f](figures/f.png)")
    assert "<h2>A <em>b</em></h2>" in h and "<li>two <code>x&lt;y</code></li>" in h
    assert '<img alt="f" src="figures/f.png">' in h


# --------------------------------------------------------------------------- end to end
def _check_report(out: Path) -> None:
    md = (out / "report.md").read_text()
    assert (out / "report.html").read_text().startswith("<!DOCTYPE html>")
    for name in TITLES:  # every figure: PNG + SVG, linked from the report
        for ext in ("png", "svg"):
            f = out / "figures" / f"{name}.{ext}"
            assert f.is_file() and f.stat().st_size > 1000, f
        assert f"figures/{name}.png" in md
    assert "could not be drawn" not in md
    res = json.loads((out / "results.json").read_text())
    keys = [f["key"] for f in res["findings"]]
    assert len(keys) == len(FINDINGS)
    rows = re.findall(r"^\| (\d+) \((\w+)\) \|", md, flags=re.M)
    assert [k for _, k in rows] == keys  # every finding has a row
    for f in res["findings"]:
        assert f["verdict"] in ("agrees", "partly", "disagrees", "not tested")
        assert not f["measured"].startswith("error"), f
    assert res["runs"] and all(r["state"] != "missing" for r in res["runs"])
    assert "Wall time" in md


def test_reproduce_tiny(tmp_path, monkeypatch):
    """The whole pipeline at a tiny size, through the CLI (CI)."""
    from typer.testing import CliRunner

    from granflow.cli import app

    monkeypatch.setenv("GRANFLOW_REPRODUCE_SCALE", "0.002")
    out = tmp_path / "repro"
    r = CliRunner().invoke(
        app,
        ["reproduce", "campbell1985", "--out", str(out), "--quick", "--jobs", "2", "--seeds", "1"],
    )
    assert r.exit_code == 0, r.output
    _check_report(out)
    res = json.loads((out / "results.json").read_text())
    assert res["meta"]["reused"] == 0 and res["meta"]["mode"] == "quick"


def test_reproduce_rejects_unknown_paper(tmp_path):
    from typer.testing import CliRunner

    from granflow.cli import app

    r = CliRunner().invoke(app, ["reproduce", "nobody2020", "--out", str(tmp_path)])
    assert r.exit_code == 2 and "unknown paper" in r.output


@pytest.mark.slow
def test_reproduce_quick(tmp_path):
    """``--quick`` as a user runs it: every case, two seeds, a complete report (16 s on
    an idle 2-core machine; CI runs it too)."""
    from granflow.reproduce import reproduce

    res = reproduce("campbell1985", tmp_path / "q", quick=True, echo=lambda s: None)
    _check_report(tmp_path / "q")
    assert res["meta"]["mode"] == "quick"


def test_seeds_that_arrest_are_told_apart_from_the_one_that_flows(tmp_path):
    """eps_w = 1: two of three 30 deg seeds crystallize (u_mean ~3 vs ~69) and the trend test
    calls them steady; the analysis relabels them 'arrested' and compares the flowing one.
    An accelerating seed that is only slower is left alone."""
    from granflow.reproduce.campbell1985.analysis import _mark_arrested
    from granflow.reproduce.data import Run, group_runs

    y = (np.arange(8) + 0.5) * 2.0
    nu = np.full(8, 0.5)

    def run(seed, u, state):
        p = _profile(
            y,
            nu=nu,
            n=nu,
            u=np.full(8, u),
            v=np.zeros(8),
            omega=np.zeros(8),
            T=np.ones(8),
            Tuu=np.ones(8),
            Tvv=np.ones(8),
            P=np.ones(8),
        )
        return Run("c", seed, tmp_path, {"state": state}, p, None)

    def _measures(rs):
        return {id(r): metrics(coarsen(r.profile, 2.0, 0.5)) for r in rs}

    runs = [
        run(1, 3.1, "steady"),
        run(2, 68.6, "steady"),
        run(3, 3.5, "steady"),
        run(4, 10.0, "accelerating"),
    ]
    _mark_arrested(runs, _measures(runs))
    assert [r.state for r in runs] == ["arrested", "steady", "arrested", "accelerating"]
    assert "3.1 vs 68.6" in runs[0].summary["error"]
    state, used = group_runs(runs)  # the flowing group, though smaller
    assert state in ("steady", "accelerating") and len(used) == 1
    # seeds that agree are left alone
    same = [run(1, 60.0, "steady"), run(2, 68.6, "steady")]
    _mark_arrested(same, _measures(same))
    assert [r.state for r in same] == ["steady", "steady"]


def _analysis_of(metrics_by_case: dict[str, dict[str, float]]):
    """An analysis whose flowing steady cases have the given scalar measures (no runs)."""
    import types

    from granflow.reproduce.campbell1985.analysis import Analysis, CaseResult

    an = Analysis.__new__(Analysis)
    an.out, an.chi_runs = None, []
    p = _profile([1.0, 3.0], nu=[0.5, 0.5])
    an.cases = {
        n: CaseResult(
            types.SimpleNamespace(name=n),
            [],
            "steady",
            [],
            p,
            p,
            p,
            {k: (v, 0.0) for k, v in m.items()},
        )
        for n, m in metrics_by_case.items()
    }
    return an


def test_a_finding_with_some_criteria_met_is_partly_and_names_the_failed_ones():
    from granflow.reproduce.campbell1985.findings import depth, eps_p

    def case(nu_max, y_mass, bluntness):
        return {"nu_max": nu_max, "y_mass": y_mass, "bluntness": bluntness, "u_mean": 50.0}

    ok = {"a30_ep0.4": case(0.8, 5, 1), "a30": case(0.7, 6, 2), "a30_ep0.8": case(0.6, 7, 3)}
    f = eps_p(_analysis_of(ok))
    assert (f.verdict, f.why) == ("agrees", "")
    some = dict(ok)
    some["a30_ep0.8"] = case(0.6, 5.5, 0.5)  # (ii) and (iii) fail
    f = eps_p(_analysis_of(some))
    assert (f.verdict, f.why) == ("partly", "failed: (ii), (iii)")
    none = {"a30_ep0.4": case(0.6, 7, 3), "a30": case(0.7, 6, 2), "a30_ep0.8": case(0.8, 5, 1)}
    f = eps_p(_analysis_of(none))
    assert (f.verdict, f.why) == ("disagrees", "failed: (i), (ii), (iii)")
    assert depth(_analysis_of(ok)).verdict == "not tested"  # its cases are missing
