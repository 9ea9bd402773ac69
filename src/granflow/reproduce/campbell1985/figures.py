"""The paper's Figs. 2-11 from the reproduction's runs, laid out as in the paper (profiles with
y/R vertical; velocity in sqrt(gR), temperature in gR), plus three supplementary figures:
the mean velocity against time of every run (S1), the period check at 2 L and 4 L (S2) and
the effect of eps_w (S3). Each function returns ``(figure, caption)``.

Profiles are drawn on 1 R strips (:func:`granflow.reproduce.data.coarsen`), the mean of the
seeds that ended in the case's state, with standard errors as horizontal bars.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ...theory import (
    NU_HEX,
    NU_M_DERIVED,
    NU_PLOT_ASYMPTOTE,
    NU_SQUARE,
    chi_enskog_disks,
    chi_jenkins_savage,
    chi_kanatani,
    chi_ogawa,
    henderson_g2,
    nu3d_from_nu,
    nu_from_nu3d,
)
from ..plotting import COLORS, MARKERS, Curve, profile_figure, save
from .analysis import Analysis, CaseResult

__all__ = ["FIGURES", "make_figures", "steady_chute_chi_points", "CHI_CASES"]

#: the steady chute cases whose strips give Fig. 4's points
CHI_CASES = (
    "a30",
    "a20",
    "a20_L10.5",
    "a30_ep0.4",
    "a30_ep0.8",
    "a30_5x4",
    "a30_13x4",
    "b30",
    "b30_L10.5",
)


def _curves(an: Analysis, names: list[tuple[str, str]]) -> list[Curve]:
    out = []
    for i, (n, label) in enumerate(names):
        c = an.get(n)
        if c is None or c.p1 is None:
            continue
        lab = label + (f" [{c.state}]" if c.state != "steady" else "")
        out.append(Curve(lab, c.p1, MARKERS[i % len(MARKERS)], COLORS[i % len(COLORS)]))
    return out


def _stats(an: Analysis, names: list[str]) -> str:
    parts = []
    for n in names:
        c = an.get(n)
        if c is None:
            continue
        st = ", ".join(f"{v} {k}" for k, v in sorted(c.states().items()))
        parts.append(f"{n}: {len(c.runs)} seeds ({st})")
    return "; ".join(parts)


def _flow20(an: Analysis) -> CaseResult | None:
    return an.flowing("a20", "a20_L10.5")


def fig2(an: Analysis):
    from matplotlib.figure import Figure

    from ...plots.snapshot import color_norm, draw_frame

    panels = [
        ("a20", "(a) 20 deg, L = 10 R"),
        ("a20_L10.5", "(a') 20 deg, L = 10.5 R"),
        ("a30", "(b) 30 deg"),
        ("a40", "(c) 40 deg"),
    ]
    frames = []
    for n, title in panels:
        c = an.get(n)
        fr = c.runs[0].frame() if c is not None and c.runs else None
        if fr is not None:
            frames.append((n, title, fr, c.runs[0]))
    fig = Figure(figsize=(3.0 * max(len(frames), 1) + 1.0, 6.5), layout="constrained")
    axes = fig.subplots(1, max(len(frames), 1), squeeze=False)[0]
    speeds = (
        np.concatenate([np.hypot(f.vel[:, 0], f.vel[:, 1]) for _, _, f, _ in frames])
        if frames
        else np.ones(1)
    )
    norm = color_norm(speeds, "speed", float(np.percentile(speeds, 99)) if len(speeds) else 1.0)
    ymax = max([float(np.percentile(f.pos[:, 1], 98)) + 4 for _, _, f, _ in frames] + [10.0])
    ymax = min(ymax, 45.0)
    coll = None
    for ax, (_, title, fr, run) in zip(axes, frames, strict=False):
        coll = draw_frame(
            ax, fr, "speed", norm=norm, ymax=ymax, title=f"{title}\n{run.state}, t = {fr.time:.4g}"
        )
    if coll is not None:
        fig.colorbar(coll, ax=list(axes), label=r"speed $|\mathbf{v}|/\sqrt{gR}$", shrink=0.7)
    cap = (
        "Fig. 2: snapshots (seed 1, last state of each run) of the 10x4 Type A flows; "
        "periodic images drawn, disks coloured by speed. The 20 deg run at L = 10 R is "
        "shown where it stopped. " + _stats(an, [n for n, *_ in frames])
    )
    return fig, cap


def fig3(an: Analysis):
    cs = _curves(an, [("a30", "10x4, 30 deg, Type A")])
    fig = profile_figure(
        cs, ["u", "nu", "T"], "Fig. 3: 10x4 Type A, alpha = 30 deg, eps_p = 0.6, eps_w = 0.8"
    )
    return fig, "Fig. 3: velocity, solid fraction and temperature. " + _stats(an, ["a30"])


def steady_chute_chi_points(an: Analysis, cases=CHI_CASES):
    """Fig. 4's points: ``(nu, chi, chi_err, case label)`` of the 2R bins (nu >= 0.05) of
    the flowing steady chute cases."""
    nu, chi, err, lab = [], [], [], []
    for n in cases:
        c = an.get(n)
        if c is None or c.p2 is None or c.state != "steady":
            continue
        p = c.p2
        ok = (p["nu"] >= 0.05) & np.isfinite(p["chi"]) & (p["chi"] > 0)
        nu += list(p["nu"][ok])
        chi += list(p["chi"][ok])
        err += list(np.nan_to_num(p.err["chi"][ok]))
        lab += [n] * int(ok.sum())
    return np.array(nu), np.array(chi), np.array(err), np.array(lab)


def _shear_points(an: Analysis) -> dict[tuple[str, str], dict[str, np.ndarray]]:
    """The shear/Couette chi points, grouped: (source, legend label) -> arrays."""
    out: dict[tuple[str, str], dict[str, list]] = {}
    for r in getattr(an, "chi_runs", []):
        p = r.get("points")
        if p is None or not len(p["nu"]):
            continue
        src = str(p["source"][0])
        lab = (
            "simple shear (Lees-Edwards)"
            if src == "shear"
            else f"Couette, Type {r.get('value')} walls"
        )
        g = out.setdefault((src, lab), {k: [] for k in ("nu", "nu_err", "chi", "chi_err")})
        for k in g:
            g[k].extend(np.asarray(p[k], dtype=float))
    return {k: {kk: np.asarray(vv) for kk, vv in v.items()} for k, v in out.items()}


def fig4(an: Analysis):
    from matplotlib.figure import Figure

    fig = Figure(figsize=(9.5, 5.2), layout="constrained")
    ax = fig.subplots()
    nu, chi, err, lab = steady_chute_chi_points(an)
    for i, n in enumerate(dict.fromkeys(lab)):
        s = lab == n
        ax.errorbar(
            nu[s],
            chi[s],
            yerr=err[s],
            fmt=MARKERS[i % len(MARKERS)],
            ms=4,
            color=COLORS[i % len(COLORS)],
            lw=0.8,
            capsize=1.5,
            label=f"chute {n}",
        )
    shear = _shear_points(an)
    for (src, lab), (mk, col) in zip(
        sorted(shear), (("o", "k"), ("s", "0.35"), ("D", "0.6"), ("^", "0.2")), strict=False
    ):
        p = shear[(src, lab)]
        ax.errorbar(
            p["nu"],
            p["chi"],
            yerr=p["chi_err"],
            xerr=p["nu_err"],
            fmt=mk,
            mfc="none",
            mec=col,
            color=col,
            ms=5,
            lw=0.8,
            capsize=1.5,
            label=lab,
        )
    x = np.linspace(0.01, 0.70, 200)
    ax.plot(
        x,
        chi_enskog_disks(x, e=1.0),
        "k-",
        lw=1.2,
        label="elastic hard disks, Kolafa & Rottner (2006): nu Z/2",
    )
    ax.plot(x, chi_enskog_disks(x, e=0.6), "k--", lw=1.0, label="Enskog inelastic disks, e = 0.6")
    x2 = np.linspace(0.01, 0.95, 200)
    ax.plot(
        x2,
        chi_enskog_disks(x2, e=1.0, g2=henderson_g2),
        ":",
        color="0.4",
        lw=1.0,
        label="elastic hard disks, Henderson (1975) (diverges at nu = 1)",
    )
    ax.axvline(NU_HEX, color="0.3", lw=0.8, ls="-.")
    ax.text(
        NU_HEX,
        0.98,
        " nu_hex = 0.9069",
        transform=ax.get_xaxis_transform(),
        rotation=90,
        va="top",
        ha="right",
        fontsize=8,
    )
    missing = []
    for fn, name in (
        (chi_jenkins_savage, "Jenkins & Savage"),
        (chi_kanatani, "Kanatani"),
        (chi_ogawa, "Ogawa et al."),
    ):
        try:
            fn(np.array([0.5]))
        except NotImplementedError:
            missing.append(name)
    ax.set_yscale("log")
    ax.set_xlim(0, 1)
    ax.set_xlabel(r"solid fraction $\nu$")
    ax.set_ylabel(r"$\chi = P/(\langle u'^2\rangle+\langle v'^2\rangle)$ (P in $\rho_p gR$)")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    note = ("not drawn (formulas not verified):\n" + ", ".join(missing)) if missing else ""
    if not shear:
        note += "\nCouette points: none (granflow.measure.rheology not available)"
    ax.set_title("Fig. 4: equation of state chi(nu), chute strips (2R bins)", fontsize=10)
    ax.text(
        0.02,
        0.98,
        note.strip(),
        transform=ax.transAxes,
        fontsize=7,
        va="top",
        bbox={"facecolor": "white", "alpha": 0.8, "edgecolor": "0.7"},
    )
    n_sh = sum(len(v["nu"]) for v in shear.values())
    cap = (
        "Fig. 4: chi = P/T with P the overburden, from the 2R bins (nu >= 0.05) of the steady "
        f"chute cases; {len(nu)} points. Open symbols: {n_sh} points from simple-shear and "
        "Couette runs (granflow.measure.rheology.fig4_chi_points, chi = sigma_yy/T, "
        "eps_p = 0.6; "
        "Couette strips more than two diameters from the walls). Theory: the hard-disk "
        "equation of state in the paper's normalisation (chi = nu Z / 2 for elastic "
        f"disks; Enskog's (1+e) form for e = 0.6). {note}. The paper plots Kanatani and "
        "Ogawa with their asymptote at "
        f"nu = {NU_PLOT_ASYMPTOTE}."
    )
    return fig, cap


def fig5(an: Analysis):
    names = [
        ("a20", "20 deg, L = 10 R"),
        ("a20_L10.5", "20 deg, L = 10.5 R"),
        ("a30", "30 deg"),
        ("a40", "40 deg"),
    ]
    cs = _curves(an, names)
    fig = profile_figure(
        cs, ["u", "nu"], "Fig. 5: 10x4 Type A, eps_p 0.6, eps_w 0.8, alpha = 20, 30, 40 deg"
    )
    return fig, (
        "Fig. 5: velocity and solid fraction against angle. The 40 deg profile is the "
        "average at the paper's run length (the flow accelerates). "
        + _stats(an, [n for n, _ in names])
    )


def fig6(an: Analysis):
    cs = _curves(an, [("a20", "20 deg, L = 10 R"), ("a20_L10.5", "20 deg, L = 10.5 R")])
    cs = [c for c in cs if "jammed" not in c.label]
    vl = {"nu": [(NU_SQUARE, "nu_s = pi/4", "--"), (NU_M_DERIVED, "nu_m (derived)", ":")]}
    fig = profile_figure(cs, ["u", "nu", "T"], "Fig. 6: 20 deg Type A (10x4), plug flow", vlines=vl)
    return fig, (
        "Fig. 6: the 20 deg flow with nu_s = pi/4 and nu_m = pi/(2 + sqrt 3) (derived, "
        "see the report). " + _stats(an, ["a20", "a20_L10.5"])
    )


def fig7(an: Analysis):
    names = [("a30_ep0.4", "eps_p = 0.4"), ("a30", "eps_p = 0.6"), ("a30_ep0.8", "eps_p = 0.8")]
    fig = profile_figure(
        _curves(an, names), ["u", "nu"], "Fig. 7: effect of eps_p (10x4, 30 deg, eps_w 0.8, Type A)"
    )
    return fig, "Fig. 7: effect of eps_p. " + _stats(an, [n for n, _ in names])


def fig8(an: Analysis):
    names = [("a30_5x4", "5x4"), ("a30", "10x4"), ("a30_13x4", "13x4")]
    fig = profile_figure(
        _curves(an, names), ["u", "nu"], "Fig. 8: effect of depth (30 deg, Type A)"
    )
    return fig, "Fig. 8: effect of flow depth. " + _stats(an, [n for n, _ in names])


def fig9(an: Analysis):
    names = [("a40_5x4", "Type A"), ("b40_5x4", "Type B")]
    fig = profile_figure(
        _curves(an, names),
        ["u"],
        "Fig. 9: 5x4, 40 deg, Type A vs B",
        notes="Augenstein & Hogg (1978) data: not available here",
        width_per_panel=4.5,
    )
    return fig, (
        "Fig. 9: velocity profiles, Type A and B, 5x4 at 40 deg, at the paper's run "
        "length. Augenstein & Hogg's measurements are not in the reference material. "
        + _stats(an, [n for n, _ in names])
    )


def fig10(an: Analysis):
    names = [("a40_4x4", "4x4, 40 deg, Type A")]
    fig = profile_figure(
        _curves(an, names),
        ["m3d"],
        "Fig. 10: 3D-equivalent mass flow rate",
        notes="m3D = nu3D <u>, nu3D = (4/3) sqrt(nu^3/pi); Ridgway & Rupp "
        "(1970) data: not available here",
        width_per_panel=4.5,
    )
    return fig, (
        "Fig. 10: m3D profile of the 4x4 40 deg Type A flow at the paper's run length. "
        + _stats(an, [n for n, _ in names])
    )


def fig11(an: Analysis):
    c = an.flowing("b30", "b30_L10.5")
    cs = _curves(an, [(c.name, f"Type B ({c.name})")]) if c is not None else []
    fig = profile_figure(
        cs,
        ["u", "nu", "T"],
        "Fig. 11: Type B, 30 deg, eps_p 0.6, eps_w 0.8",
        notes="theory profiles (Savage 1982, Ogawa et al. 1980): a later "
        "issue. Top axis of the nu panel: nu3D = (4/3) sqrt(nu^3/pi); a 3D "
        "theory's nu3D maps to nu = pi^(1/3) (3 nu3D/4)^(2/3) (the printed "
        "pi^(1/2)(3 nu3D/4)^(3/2) does not invert it); theory temperatures "
        "x 2/3",
    )
    ax = fig.axes[1]
    sec = ax.secondary_xaxis(
        "top",
        functions=(
            lambda x: nu3d_from_nu(np.clip(x, 0, None)),
            lambda x: nu_from_nu3d(np.clip(x, 0, None)),
        ),
    )
    sec.set_xlabel(r"$\nu_{3D}$", fontsize=8)
    return fig, ("Fig. 11: the Type B flow. " + _stats(an, ["b30", "b30_L10.5"]))


def figS1(an: Analysis):
    from matplotlib.figure import Figure
    from matplotlib.ticker import MaxNLocator

    names = [n for n, c in an.cases.items() if any(r.series is not None for r in c.runs)]
    ncol = 5
    nrow = max(1, math.ceil(len(names) / ncol))
    fig = Figure(figsize=(2.6 * ncol, 2.0 * nrow + 0.5))
    fig.subplots_adjust(left=0.06, right=0.99, bottom=0.08, top=0.95, wspace=0.3, hspace=0.55)
    axes = fig.subplots(nrow, ncol, squeeze=False).ravel()
    for ax, n in zip(axes, names, strict=False):
        c = an[n]
        states = []
        for i, r in enumerate(c.runs):
            if r.series is None:
                continue
            s = r.series
            step = max(1, len(s["time"]) // 300)  # a few hundred points per curve
            ax.plot(s["time"][::step], s["u"][::step], lw=0.6, color=COLORS[i % len(COLORS)])
            t0 = (r.summary.get("transient") or {}).get("time")
            if t0:
                ax.axvline(t0, color=COLORS[i % len(COLORS)], lw=0.5, ls=":")
            states.append(r.state[:5])
        ax.set_title(f"{n}: {' '.join(states[:4])}{' ...' if len(states) > 4 else ''}", fontsize=7)
        ax.xaxis.set_major_locator(MaxNLocator(3))
        ax.yaxis.set_major_locator(MaxNLocator(3))
        ax.tick_params(labelsize=6)
    for ax in axes[len(names) :]:
        ax.set_visible(False)
    fig.text(
        0.5,
        0.01,
        "time t/sqrt(R/g) (dotted: start of averaging; title: end state of each seed)",
        ha="center",
        fontsize=8,
    )
    fig.text(0.005, 0.5, "mean velocity <u>/sqrt(gR)", va="center", rotation=90, fontsize=8)
    return fig, "Fig. S1: the mean velocity of every run against time, with its end state."


def figS2(an: Analysis):
    names = [
        ("a30", "L = 10 R (10x4)"),
        ("a30_2L", "L = 20 R (10x8)"),
        ("a30_4L", "L = 40 R (10x16)"),
    ]
    fig = profile_figure(
        _curves(an, names), ["u", "nu", "T"], "Fig. S2: the period L (30 deg Type A, same depth)"
    )
    return fig, "Fig. S2: is L = 10 R long enough? " + _stats(an, [n for n, _ in names])


def figS3(an: Analysis):
    names = [("a30_ew0.6", "eps_w = 0.6"), ("a30", "eps_w = 0.8"), ("a30_ew1.0", "eps_w = 1.0")]
    fig = profile_figure(
        _curves(an, names), ["u", "nu", "T"], "Fig. S3: effect of eps_w (10x4, 30 deg, eps_p 0.6)"
    )
    return fig, "Fig. S3: effect of eps_w. " + _stats(an, [n for n, _ in names])


FIGURES = {
    "fig2": fig2,
    "fig3": fig3,
    "fig4": fig4,
    "fig5": fig5,
    "fig6": fig6,
    "fig7": fig7,
    "fig8": fig8,
    "fig9": fig9,
    "fig10": fig10,
    "fig11": fig11,
    "figS1": figS1,
    "figS2": figS2,
    "figS3": figS3,
}


_AN: Analysis | None = None  # the analysis a forked figure worker draws from


def _draw(name: str, out: Path) -> tuple[str, dict]:
    try:
        fig, cap = FIGURES[name](_AN)
        files = save(fig, out / name)
        return name, {"files": [str(p.relative_to(out.parent)) for p in files], "caption": cap}
    except Exception as err:  # noqa: BLE001 - the report says which figure failed
        import traceback

        return name, {
            "error": f"{type(err).__name__}: {err}",
            "traceback": traceback.format_exc(),
            "files": [],
        }


def make_figures(an: Analysis, out: Path, jobs: int = 1) -> dict[str, dict]:
    """Draw every figure to ``out/<name>.png`` and ``.svg``; returns name -> {files, caption}
    (or {error} if a figure could not be drawn). ``jobs`` > 1 draws them in forked worker
    processes (where ``fork`` exists), the costliest first."""
    global _AN
    out.mkdir(parents=True, exist_ok=True)
    _AN = an
    names = sorted(FIGURES, key=lambda n: n not in ("figS1", "fig2", "fig4"))
    res: dict[str, dict] = {}
    try:
        if jobs > 1:
            import concurrent.futures as cf
            import multiprocessing

            try:
                ctx = multiprocessing.get_context("fork")
            except ValueError:
                ctx = None
            if ctx is not None:
                with cf.ProcessPoolExecutor(max_workers=jobs, mp_context=ctx) as pool:
                    for name, r in pool.map(_draw, names, [out] * len(names)):
                        res[name] = r
        for name in names:
            if name not in res:
                res[name] = _draw(name, out)[1]
    finally:
        _AN = None
    return {n: res[n] for n in FIGURES}
