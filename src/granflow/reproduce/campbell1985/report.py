"""``report.md`` (and ``report.html``) of a Campbell & Brennen (1985) reproduction."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ...theory import NU_HEX, NU_M_DERIVED, NU_SQUARE
from .analysis import Analysis
from .cases import CASES
from .findings import Finding

__all__ = ["render"]

FIGURE_CASES = {
    "fig2": ["a20", "a20_L10.5", "a30", "a40"],
    "fig3": ["a30"],
    "fig4": [
        "a30",
        "a20",
        "a20_L10.5",
        "a30_ep0.4",
        "a30_ep0.8",
        "a30_5x4",
        "a30_13x4",
        "b30",
        "b30_L10.5",
    ],
    "fig5": ["a20", "a20_L10.5", "a30", "a40", "a40_long"],
    "fig6": ["a20", "a20_L10.5"],
    "fig7": ["a30_ep0.4", "a30", "a30_ep0.8"],
    "fig8": ["a30_5x4", "a30", "a30_13x4"],
    "fig9": ["a40_5x4", "b40_5x4"],
    "fig10": ["a40_4x4"],
    "fig11": ["b30", "b30_L10.5"],
    "figS1": [],
    "figS2": ["a30", "a30_2L", "a30_4L"],
    "figS3": ["a30_ew0.6", "a30", "a30_ew1.0"],
}

TITLES = {
    "fig2": "Fig. 2 - snapshots at 20, 30 and 40 deg",
    "fig3": "Fig. 3 - the base case: velocity, solid fraction, temperature",
    "fig4": "Fig. 4 - the equation of state chi(nu)",
    "fig5": "Fig. 5 - velocity and solid fraction against angle",
    "fig6": "Fig. 6 - the 20 deg plug",
    "fig7": "Fig. 7 - effect of eps_p",
    "fig8": "Fig. 8 - effect of depth",
    "fig9": "Fig. 9 - Type A vs Type B (vs Augenstein & Hogg)",
    "fig10": "Fig. 10 - 3D-equivalent mass flow rate (vs Ridgway & Rupp)",
    "fig11": "Fig. 11 - Type B (vs the theories of Savage and Ogawa et al.)",
    "figS1": "Fig. S1 - mean velocity against time, every run",
    "figS2": "Fig. S2 - the period L: 10 R, 20 R, 40 R",
    "figS3": "Fig. S3 - effect of eps_w",
}


def _n(x: Any, fmt: str = ",.0f") -> str:
    if x is None:
        return "-"
    try:
        if isinstance(x, float) and not math.isfinite(x):
            return "-"
        return format(x, fmt)
    except (TypeError, ValueError):
        return str(x)


def _yes(x: Any) -> str:
    return "-" if x is None else str(x)


def _cell(s: str) -> str:
    return str(s).replace("|", "\\|").replace("\n", " ")


def _run_table(an: Analysis, names: list[str]) -> list[str]:
    rows = [
        "(verdict: of the averaging window, with the drift of <u> over it; * = "
        "granflow.measure's trend test was undetermined for this short window and the "
        "batch-means trend of the run's <u> series is used.)",
        "",
        "| run | state | verdict (drift) | collisions | averaged | averaged time | "
        "warm-up end | steady at start | slip ratio | max nu | wall s |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in an.summary_rows():
        if r["run"].rsplit(".s", 1)[0] not in names:
            continue
        drift = r["drift"]
        verdict = (
            r["verdict"]
            + ("*" if r.get("verdict_source") == "series" else "")
            + (
                f" ({100 * drift:+.1f} %)"
                if isinstance(drift, float) and math.isfinite(drift)
                else ""
            )
        )
        state = r["state"] + (f": {_cell(r['error'][:90])}" if r["error"] else "")
        rows.append(
            f"| {r['run']} | {state} | {verdict} | {_n(r['collisions'])} | "
            f"{_n(r['averaged'])} | {_n(r['averaged_time'], '.4g')} | "
            f"{_n(r['warmup_end'])} | {_yes(r['steady_at_start'])} | "
            f"{_n(r['slip_ratio'], '.3f')} | {_n(r['max_nu'], '.3f')} | "
            f"{_n(r['wall_seconds'], '.1f')} |"
        )
    return rows


def _chi_table(an: Analysis) -> list[str]:
    runs = getattr(an, "chi_runs", [])
    if not runs:
        return []
    rows = [
        "",
        "| shear/Couette run | state | collisions (averaged) | points | nu range | "
        "chi range | wall s |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in runs:
        p = r.get("points")
        npts = len(p["nu"]) if p is not None else 0
        nur = chir = "-"
        if npts:
            nur = f"{np.min(p['nu']):.3f}-{np.max(p['nu']):.3f}"
            chir = f"{np.min(p['chi']):.3g}-{np.max(p['chi']):.3g}"
        st = r.get("state", "?") + (
            f": {_cell(str(r.get('error', ''))[:80])}" if r.get("error") else ""
        )
        rows.append(
            f"| {r['name']} | {st} | {_n(r.get('collisions'))} "
            f"({_n(r.get('averaged'))}) | {npts} | {nur} | {chir} | "
            f"{_n(r.get('wall_seconds'), '.1f')} |"
        )
    return rows


def _findings_table(findings: list[Finding]) -> list[str]:
    rows = [
        "| # | fig. | the paper | criterion | granflow measured | verdict | why / note |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    for i, f in enumerate(findings, 1):
        rows.append(
            f"| {i} ({f.key}) | {f.figure} | {_cell(f.claim)} | {_cell(f.criterion)} | "
            f"{_cell(f.measured)} | **{f.verdict}** | {_cell(f.why)} |"
        )
    return rows


NU_M_DERIVATION = f"""\
**nu_m, the largest solid fraction that permits shearing** (Fig. 6). The paper takes nu_m from
Campbell's thesis, which is not available here, so granflow derives an estimate
(`granflow.theory.packings.nu_sliding_blocks`, `NU_M_DERIVED`); it is *not* Campbell's number.

Assume shear happens by straight rows of disks sliding past each other along x. Two rows that
slide past each other must pass through every relative offset, including the one with a disk
of the upper row directly above a disk of the lower row, so the centre lines of two rows that
slip relative to each other must be at least one diameter d = 2R apart. Rows that do not slip
relative to each other can nest, staggered, at sqrt(3) d/2 (hexagonal packing), and within a
row the disks can touch (spacing d). Let the material shear as blocks of k rows separated by
slip lines. One period of k rows is (k - 1) sqrt(3) d/2 + d high and holds k disks per
length d, so

    nu_k = k (pi d^2/4) / (d [(k - 1) sqrt(3) d/2 + d]) = (k pi/4) / (1 + (k - 1) sqrt(3)/2).

k = 1 (every row slips): nu_1 = pi/4 = {NU_SQUARE:.4f} = nu_s, the square packing. k = 2 (every
disk still lies on a slip line): nu_2 = pi/(2 + sqrt 3) = {NU_M_DERIVED:.4f}. k -> infinity:
nu -> pi/(2 sqrt 3) = {NU_HEX:.4f} (hexagonal close packing, where the shear localizes on ever
rarer slip lines). Since the paper marks nu_m separately from nu_s and the 20 deg plug lies
above both, the densest arrangement in which every disk takes part in the shearing, k = 2,
nu_m = {NU_M_DERIVED:.4f}, is the value drawn in Fig. 6 and used by the plug criterion.
"""

CHI_NOTE = """\
**Fig. 4's theory curves.** The paper compares its chi(nu) = P/(<u'^2> + <v'^2>) (P the
overburden, in rho_p g R) with Jenkins & Savage (1983), Kanatani (1979) and Ogawa et al.
(1980). None of their pressure formulas could be verified from the sources available to the
project (`granflow.theory.chi_jenkins_savage`, `chi_kanatani` and `chi_ogawa` raise
`NotImplementedError` and say what is needed); granflow does not invent them, so they are not
drawn. What is drawn is the published elastic hard-disk equation of state in the paper's
normalisation: with n = nu/(pi R^2) and kT/m = T/2 (T = <u'^2> + <v'^2>), P = n kT Z(nu)
gives chi = P/(rho_p T) = nu Z(nu)/2 (`chi_enskog_disks(nu, e=1)`; Z of Kolafa & Rottner 2006,
valid to nu ~ 0.70, and of Henderson 1975, which diverges at nu = 1 like Jenkins & Savage's);
and the Enskog form for inelastic disks, chi = (nu/2)[1 + (1 + e) nu g2(nu)] with e = 0.6,
derived in `granflow.theory.equations_of_state` (the collisional momentum transfer scales with
(1 + e)/2). Neither is a theory of the paper; they show what an elastic (or Enskog) dense gas
gives for the paper's definition of chi. Couette-flow points (open symbols):
`granflow.measure.rheology.fig4_chi_points` (the Couette issue's code), one task per run:
simple shear with Lees-Edwards images at nu = 0.2 ... 0.7 and wall-bounded Couette cells
with Type A and Type B walls (8x8 disks, 20 R gap, U = 10 sqrt(gR)), eps_p = 0.6; there
chi = sigma_yy/T with the
measured normal stress (no overburden), Couette strips more than two diameters from the
walls. Their run table follows.
"""

CONVERSION_NOTE = """\
**3D conversions (Figs. 10, 11).** nu_3D = (4/3) sqrt(nu^3/pi) (equal interparticle spacing,
`granflow.theory.nu3d_from_nu`) and m_3D = nu_3D <u>/sqrt(gR) (`mass_flow_rate_3d`). The paper
says the abscissas of Fig. 11 (3D theories against the 2D simulation) are
pi^(1/2) (3 nu_3D/4)^(3/2); that is not the inverse of its own nu_3D(nu) (substituting gives
nu^(9/4) pi^(-1/4)); the inverse is nu = pi^(1/3) (3 nu_3D/4)^(2/3)
(`granflow.theory.nu_from_nu3d`; the printed form is kept as `nu_from_nu3d_as_printed`), so
the exponents were most likely misprinted. Fig. 11 here plots the simulation's nu with a
secondary nu_3D axis through the true inverse; the theories' temperatures would be multiplied
by 2/3 (`t_paper_from_3d_theory`) when their profiles land.
"""


def render(
    an: Analysis, findings: list[Finding], figures: dict[str, dict], meta: dict[str, Any]
) -> str:
    L: list[str] = []
    L.append(
        "# Reproduction of Campbell & Brennen (1985), *Chute flows of granular material: "
        "some computer simulations*"
    )
    L.append("")
    L.append(f"Command: `{meta.get('command', '')}`  ")
    L.append(
        f"Mode: **{meta.get('mode')}** (scale {meta.get('scale')}), {meta.get('n_runs')} "
        f"runs, {meta.get('jobs')} worker processes on {meta.get('cpus')} cores; granflow "
        f"{meta.get('version')} ({meta.get('git', 'unknown commit')}), {meta.get('date')}."
    )
    L.append("")
    L.append(
        f"Wall time: **{meta.get('wall_seconds', 0):.0f} s** in total "
        f"({meta.get('run_seconds', 0):.0f} s simulating, summed over runs: "
        f"{meta.get('cpu_seconds', 0):.0f} worker-seconds; figures and report "
        f"{meta.get('post_seconds', 0):.0f} s). "
        f"{meta.get('reused', 0)} runs were reused from an earlier invocation. All runs "
        f"of this directory, reused ones included, took "
        f"{meta.get('all_run_seconds', 0):.0f} worker-seconds (at least "
        f"{meta.get('all_run_seconds', 0) / max(1, meta.get('jobs') or 1):.0f} s of wall "
        f"time with {meta.get('jobs')} workers)."
    )
    L.append("")
    L.append(f"Profiles measured by: {meta.get('measurer')}.")
    L.append("")
    n_ag = sum(f.verdict == "agrees" for f in findings)
    n_pa = sum(f.verdict == "partly" for f in findings)
    n_di = sum(f.verdict == "disagrees" for f in findings)
    n_un = sum(f.verdict == "not tested" for f in findings)
    L.append(f"**Findings: {n_ag} agree, {n_pa} partly, {n_di} disagree, {n_un} not tested.**")
    if meta.get("mode") != "full":
        L.append("")
        L.append(
            "*This is a shortened run (fewer collisions, same code path): the numbers "
            "below are not converged and the verdicts are not meaningful; run without "
            "`--quick` for the reproduction.*"
        )
    L.append("")
    L.append("## The paper's findings")
    L.append("")
    L.append(
        "Quantities (on 2R bins; bin 0 holds the first layer of disks): u_slip = <u> of "
        "bin 0; u_max = the largest <u> of a bin with nu >= 0.05; nu_wall, T_wall = bin 0; "
        "u_mean = particle-weighted mean velocity; y_mass = centre-of-mass height; errors "
        "are standard errors (block averaging within runs, the seed scatter across runs, "
        "whichever is larger); 'seeds a..b' is the range over seeds. The criteria were "
        "fixed before the full results were looked at."
    )
    L.append("")
    L.extend(_findings_table(findings))
    L.append("")
    L.append("## Figures")
    for name, title in TITLES.items():
        L.append("")
        L.append(f"### {title}")
        L.append("")
        fr = figures.get(name, {})
        if fr.get("error"):
            L.append(f"**The figure could not be drawn:** `{fr['error']}`")
        else:
            png = next((f for f in fr.get("files", []) if f.endswith(".png")), None)
            svg = next((f for f in fr.get("files", []) if f.endswith(".svg")), None)
            if png:
                L.append(f"![{name}]({png})")
                L.append("")
            L.append(f"{fr.get('caption', '')} ([PNG]({png}), [SVG]({svg}))")
        names = FIGURE_CASES.get(name) or []
        if names:
            L.append("")
            L.extend(_run_table(an, names))
        if name == "fig4":
            L.append("")
            L.append(CHI_NOTE)
            L.extend(_chi_table(an))
        if name == "fig6":
            L.append("")
            L.append(NU_M_DERIVATION)
        if name in ("fig11",):
            L.append("")
            L.append(CONVERSION_NOTE)
    L.append("")
    L.append("## Cases and protocol")
    L.append("")
    L.append(
        "Every run is a granflow config in `examples/campbell1985/<case>.s<seed>.toml` "
        "(`granflow run` accepts each). Steady cases warm up for at least half of "
        "`run.collisions - measure.average_collisions` and until MSER-5 (White 1997) finds "
        "the transient over and a batch-means trend test finds the rest steady, then "
        "average `measure.average_collisions` (2,000,000 in the full run: 100 x the "
        "paper's 20,000). The 40 deg flows never become steady in granflow, so they use "
        "the paper's run length (200,000 collisions for 40 disks, scaled with the number "
        "of disks), average its last 10 % and use ten seeds (10 x the paper's "
        "statistics). The verdict of the averaging window: accelerating / decelerating if "
        "the fitted trend of <u> is more than 3 standard errors from zero and changes <u> "
        "by more than 5 % over the window, else steady. The paper does not give its "
        "eps_p values of Fig. 7 nor its eps_w values; granflow uses 0.4/0.6/0.8 and "
        "0.6/0.8/1.0. The start: a perturbed lattice with u, v in [-3, 3] plus a mean "
        "flow of 5 sqrt(gR) and spins in [-3, 3] (the paper does not give its velocity "
        "scale; from rest the flow collapses onto the floor)."
    )
    L.append("")
    L.append("| case | what | seeds | protocol | figures | note |")
    L.append("| --- | --- | --- | --- | --- | --- |")
    for c in CASES:
        if c.name not in an.cases:
            continue
        res = an[c.name]
        L.append(
            f"| {c.name} | {c.title} | {len(res.runs)} | {c.protocol} | "
            f"{', '.join(c.figures) or '-'} | {_cell(c.note)} |"
        )
    L.append("")
    L.append("## Known limitations")
    L.append("")
    for item in meta.get("limitations", []):
        L.append(f"- {item}")
    L.append("")
    L.append("## All runs")
    L.append("")
    L.extend(_run_table(an, [c.name for c in CASES]))
    L.append("")
    return "\n".join(L)


def _finite(x: float) -> bool:
    return isinstance(x, float) and np.isfinite(x)
