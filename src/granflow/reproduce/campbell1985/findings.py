"""The paper's findings, each with an explicit criterion, the number granflow measured and a
verdict (``agrees``, ``partly``, ``disagrees``, ``not tested``).

The criteria were fixed before the full runs were looked at; the quantities they use are
defined in :mod:`granflow.reproduce.campbell1985.analysis`. "x ± e" is a value and its
standard error (block averaging within runs, seed scatter across runs, the larger); the
seed range follows where there are several seeds.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ...theory.packings import NU_HEX, NU_M_DERIVED, NU_SQUARE
from .analysis import Analysis, CaseResult

__all__ = ["Finding", "FINDINGS", "evaluate"]

AGREE, PARTLY, DISAGREE, UNTESTED = "agrees", "partly", "disagrees", "not tested"


@dataclass
class Finding:
    key: str
    figure: str
    claim: str  # the paper's words
    criterion: str
    measured: str = ""
    verdict: str = UNTESTED
    why: str = ""


def _f(x: float, d: int = 3) -> str:
    return f"{x:.{d}g}" if np.isfinite(x) else "n/a"


def _missing(f: Finding, *names: str) -> Finding:
    f.verdict = UNTESTED
    f.measured = "no flowing run with profiles for " + ", ".join(names)
    f.why = "the case jammed or failed in every seed (see its table)"
    return f


def _verdict(*met: bool) -> str:
    """``agrees`` if every criterion is met, ``partly`` if some are, ``disagrees`` if none."""
    n_ok = sum(bool(c) for c in met)
    return AGREE if n_ok == len(met) else (PARTLY if n_ok else DISAGREE)


def _judge(f: Finding, *met: bool, labels: tuple[str, ...] = ("(i)", "(ii)", "(iii)")) -> None:
    """Set ``f``'s verdict from its criteria ``met`` and its ``why`` to "failed: " and the
    ``labels`` of the criteria not met (empty if all are)."""
    f.verdict = _verdict(*met)
    failed = [s for s, c in zip(labels, met, strict=True) if not c]
    f.why = "failed: " + ", ".join(failed) if failed else ""


def _and(why: str, note: str) -> str:
    """``why`` with ``note`` appended ("; " between them if ``why`` is not empty)."""
    return (why + "; " if why else "") + note


def _gt(a: CaseResult, b: CaseResult, key: str, sig: float = 2.0) -> bool:
    """a > b by more than ``sig`` combined standard errors."""
    d = a.value(key) - b.value(key)
    e = math.hypot(a.error(key) or 0.0, b.error(key) or 0.0)
    return d > sig * e


# --------------------------------------------------------------------------- findings
def slip(an: Analysis) -> Finding:
    f = Finding(
        "slip",
        "3",
        "Type A, 30 deg: a slip velocity at the wall amounting to about 50 "
        "percent of the maximum velocity",
        "0.35 <= u_slip / u_max <= 0.65",
    )
    a = an.flowing("a30")
    if a is None:
        return _missing(f, "a30")
    r = a.value("slip_ratio")
    f.measured = (
        f"u_slip = {a.fmt('u_slip')}, u_max = {a.fmt('u_max')}, ratio {a.fmt('slip_ratio', 2)}"
    )
    f.verdict = AGREE if 0.35 <= r <= 0.65 else DISAGREE
    if f.verdict == DISAGREE:
        f.why = "the slip is outside the band around one half"
    return f


def nu_shape(an: Analysis) -> Finding:
    f = Finding(
        "nu_shape",
        "3",
        "the solid fraction attains its maximum in the centre of the "
        "flow, with a region of reduced density next to the bottom and a 'saltated' "
        "region of lower density on the upper surface",
        "(i) the densest 2R bin is not one of the two next to the floor (y > 4 R); "
        "(ii) nu_wall <= 0.75 nu_max; (iii) above the densest bin a layer >= 4 R thick "
        "with 0.01 <= nu < nu_max / 2",
    )
    a = an.flowing("a30")
    if a is None:
        return _missing(f, "a30")
    p = a.p2
    j = int(np.nanargmax(p["nu"]))
    nm = p["nu"][j]
    above = (p.y > p.y[j]) & (p["nu"] >= 0.01) & (p["nu"] < nm / 2)
    salt = float(above.sum() * p.width)
    c1 = p.y[j] > 4.0
    c2 = a.value("nu_wall") <= 0.75 * nm
    c3 = salt >= 4.0
    f.measured = (
        f"nu_max = {a.fmt('nu_max')} at y = {p.y[j]:.0f} R; nu_wall = "
        f"{a.fmt('nu_wall')}; saltated layer {salt:.0f} R thick"
    )
    _judge(f, c1, c2, c3)
    return f


def t_wall(an: Analysis) -> Finding:
    f = Finding(
        "T_wall",
        "3",
        "the largest temperature is found in the high shear zone next to the wall",
        "the hottest 2R bin with nu >= 0.05 is within 4 R of the floor",
    )
    a = an.flowing("a30")
    if a is None:
        return _missing(f, "a30")
    p = a.p2
    ok = (p["nu"] >= 0.05) & np.isfinite(p["T"])
    j = int(np.nanargmax(np.where(ok, p["T"], -np.inf)))
    interior = p["T"][(p.y > 4) & ok]
    f.measured = (
        f"T_max = {p['T'][j]:.3g} ± {p.err['T'][j]:.2g} at y = {p.y[j]:.0f} R; "
        f"T_wall = {a.fmt('T_wall')}; interior (y > 4 R) T from "
        f"{_f(np.nanmin(interior)) if len(interior) else 'n/a'} to "
        f"{_f(np.nanmax(interior)) if len(interior) else 'n/a'}"
    )
    f.verdict = AGREE if p.y[j] < 4.0 else DISAGREE
    return f


def chi_rise(an: Analysis) -> Finding:
    from .figures import steady_chute_chi_points

    f = Finding(
        "chi",
        "4",
        "chi(nu) appears to asymptote to infinity near nu = 0.91, the "
        "maximum possible packing of disks",
        "a weighted fit of 1/chi = a (nu_c - nu) to the chute points with nu >= 0.4 "
        "gives 0.85 <= nu_c <= 0.96, and the mean chi rises monotonically over nu "
        "bins 0.1 wide from 0.3 up",
    )
    nu, chi, err, _ = steady_chute_chi_points(an)
    if len(nu) < 5:
        return _missing(f, "the steady chute cases")
    sel = (nu >= 0.4) & np.isfinite(chi) & (chi > 0)
    nc = math.nan
    if sel.sum() >= 3:
        y = 1.0 / chi[sel]
        w = 1.0 / np.maximum((err[sel] / chi[sel]) * y, 1e-3 * y) ** 2
        A = np.vstack([np.ones(sel.sum()), nu[sel]]).T
        W = np.sqrt(w)
        coef, *_ = np.linalg.lstsq(A * W[:, None], y * W, rcond=None)
        if coef[1] < 0:
            nc = -coef[0] / coef[1]
    edges = np.arange(0.3, 1.0, 0.1)
    means = []
    for lo in edges:
        s = (nu >= lo) & (nu < lo + 0.1)
        if s.sum():
            means.append((lo, float(np.mean(chi[s]))))
    mono = all(b[1] > a[1] for a, b in zip(means, means[1:], strict=False))
    f.measured = (
        f"{len(nu)} points, nu up to {nu.max():.3f}; fitted nu_c = {_f(nc)}; bin "
        "means " + ", ".join(f"{lo:.1f}-{lo + 0.1:.1f}: {m:.3g}" for lo, m in means)
    )
    ok1 = 0.85 <= nc <= 0.96
    f.verdict = _verdict(ok1, mono)
    base = an.flowing("a30")
    if base is not None:
        # the paper's T (<u^2> - <u>^2 over time) includes the slow fluctuations of the whole
        # flow's velocity; in a 40-disk system they are not small
        v = []
        for r in base.used:
            s = r.series
            start = (r.summary.get("transient") or {}).get("collisions")
            if s is not None and start is not None:
                w = s["collisions"] >= start
                if w.sum() > 10:
                    v.append(float(np.var(s["u"][w])))
        core = base.p2["T"][np.nanargmax(base.p2["nu"])]
        if v:
            f.measured += (
                f". Note: in a30 the variance in time of the mean velocity of all "
                f"disks is {np.mean(v):.3g} gR, against T = {core:.3g} gR at the "
                "densest bin: the paper's T (<u^2> - <u>^2 over time) includes "
                "these whole-flow fluctuations, which lowers the chute chi"
            )
    if not ok1:
        f.why = f"the fitted divergence is not near close packing (nu_hex = {NU_HEX:.4f})"
    if not mono:
        f.why = _and(f.why, "chi is not monotonic in nu")
    return f


def _angles(an: Analysis):
    a20 = an.flowing("a20", "a20_L10.5")
    return a20, an.flowing("a30"), an.flowing("a40")


def numax_angle(an: Analysis) -> Finding:
    f = Finding(
        "numax_angle",
        "5",
        "the maximum solid fraction decreases as a function of inclination angle",
        "nu_max(20) > nu_max(30) > nu_max(40), each by more than 2 standard errors",
    )
    a20, a30, a40 = _angles(an)
    if None in (a20, a30, a40):
        return _missing(f, "a20 / a20_L10.5, a30, a40")
    f.measured = (
        f"nu_max: 20 deg ({a20.name}) {a20.fmt('nu_max')}, 30 deg "
        f"{a30.fmt('nu_max')}, 40 deg {a40.fmt('nu_max')}"
    )
    c1, c2 = _gt(a20, a30, "nu_max"), _gt(a30, a40, "nu_max")
    f.verdict = _verdict(c1, c2)
    if a40.state != "steady":
        f.why = _transient40(a30, a40)
    return f


def _transient40(a30: CaseResult, a40: CaseResult) -> str:
    return (
        f"the 40 deg flow is {a40.state} (granflow finds no steady state at 40 deg): its "
        "profile is the average at the paper's run length (t ~ 140 sqrt(R/g)), where it "
        f"is still speeding up from the start (u_mean {a40.fmt('u_mean')} vs "
        f"{a30.fmt('u_mean')} in the steady 30 deg flow) and has not yet developed the "
        "dilute, agitated floor layer; it is a different stage of the flow than the "
        "steady 30 deg one"
    )


def angle_layer(an: Analysis) -> Finding:
    f = Finding(
        "angle_layer",
        "2",
        "as the angle (and so the velocity and shear rate) "
        "increases, the bulk of the flow rides on a lower solid fraction layer of "
        "highly agitated particles",
        "nu_wall decreases and T_wall increases from 20 to 30 to 40 deg",
    )
    a20, a30, a40 = _angles(an)
    if None in (a20, a30, a40):
        return _missing(f, "a20 / a20_L10.5, a30, a40")
    nw = [x.value("nu_wall") for x in (a20, a30, a40)]
    tw = [x.value("T_wall") for x in (a20, a30, a40)]
    f.measured = (
        "nu_wall "
        + " / ".join(x.fmt("nu_wall") for x in (a20, a30, a40))
        + "; T_wall "
        + " / ".join(x.fmt("T_wall") for x in (a20, a30, a40))
    )
    c1 = nw[0] > nw[1] > nw[2]
    c2 = tw[0] < tw[1] < tw[2]
    f.verdict = _verdict(c1, c2)
    if a40.state != "steady" and f.verdict != AGREE:
        f.why = (
            (
                "20 -> 30 deg agrees (nu_wall falls, T_wall rises); 30 -> 40 does not: "
                + _transient40(a30, a40)
            )
            if (nw[0] > nw[1] and tw[0] < tw[1])
            else _transient40(a30, a40)
        )
    return f


def _plug_numbers(a: CaseResult) -> dict | None:
    """The plug of a 20 deg profile: the densest contiguous run of 2R bins (not bin 0) with
    nu > nu_s, the shear rate across it (or across its neighbours for a one-bin plug) and
    across its part with nu > nu_m, the largest shear rate between neighbouring bins of the
    flow, and the temperatures in it."""
    p = a.p2
    nu = p["nu"]
    dense = (nu > NU_SQUARE) & (np.arange(len(nu)) > 0)
    runs, cur = [], []
    for i, d in enumerate(dense):
        if d:
            cur.append(i)
        elif cur:
            runs.append(cur)
            cur = []
    if cur:
        runs.append(cur)
    du = np.abs(np.diff(p["u"]) / p.width)
    ok_du = np.isfinite(du) & (nu[1:] >= 0.05) & (nu[:-1] >= 0.05)
    gmax = float(np.nanmax(np.where(ok_du, du, np.nan))) if ok_du.any() else math.nan
    out = {"gmax": gmax, "nu_max": float(np.nanmax(nu))}
    if not runs:
        return out

    def across(idx):
        i0, i1 = idx[0], idx[-1]
        if i1 == i0:
            i0, i1 = max(i0 - 1, 0), min(i0 + 1, len(nu) - 1)
        return abs(p["u"][i1] - p["u"][i0]) / (p.y[i1] - p.y[i0])

    r = max(runs, key=lambda k: np.nanmax(nu[k]))
    rm = [i for i in r if nu[i] > NU_M_DERIVED]
    out.update(
        bins=r,
        y0=p.y[r[0]] - p.width / 2,
        y1=p.y[r[-1]] + p.width / 2,
        nu_plug=float(np.nanmax(nu[r])),
        g=across(r),
        g_m=across(rm) if rm else math.nan,
        n_m=len(rm),
        T=a.p2["T"][r],
        T_err=a.p2.err["T"][r],
    )
    return out


def plug(an: Analysis) -> Finding:
    f = Finding(
        "plug",
        "6",
        "at 20 deg a non-shearing plug in the centre of the flow: nu above "
        "nu_s and nu_m, zero shear rate, but a non-zero temperature",
        f"a contiguous run of 2R bins (not bin 0) with nu > nu_s = {NU_SQUARE:.4f} "
        f"whose densest bin exceeds nu_m = {NU_M_DERIVED:.4f}; across it |du/dy| <= 0.1 "
        "of the largest |du/dy| between neighbouring bins of the flow (a plug of one "
        "bin: the bins next to it are used); its T > 3 standard errors",
    )
    a = an.flowing("a20", "a20_L10.5")
    if a is None:
        return _missing(f, "a20, a20_L10.5")
    q = _plug_numbers(a)
    if "bins" not in q:
        f.measured = (
            f"{a.name}: nu_max = {a.fmt('nu_max')}; no bin above nu_s; largest "
            f"shear rate {_f(q['gmax'])}"
        )
        f.verdict = DISAGREE
        f.why = "no region of the flow is denser than the square packing"
        return f
    c1 = bool(q["nu_plug"] > NU_M_DERIVED)
    c2 = bool(q["g"] <= 0.1 * q["gmax"])
    c3 = bool(np.all(q["T"] > 3 * q["T_err"]))
    f.measured = (
        f"{a.name} ({len(a.used)} of {len(a.runs)} seeds): plug y = {q['y0']:.0f}-"
        f"{q['y1']:.0f} R, nu up to {q['nu_plug']:.3f}; |du/dy| across it "
        f"{q['g']:.3g} vs largest {q['gmax']:.3g}"
        + (f" (across its {q['n_m']} bins above nu_m: {_f(q['g_m'])})" if q["n_m"] >= 2 else "")
        + f"; T in it {', '.join(f'{t:.2g}' for t in q['T'])}"
    )
    if a.name == "a20":
        b = an.flowing("a20_L10.5")
        qb = _plug_numbers(b) if b is not None else None
        if qb and "bins" in qb:
            f.measured += (
                f". For comparison a20_L10.5: plug y = {qb['y0']:.0f}-{qb['y1']:.0f} R, "
                f"nu up to {qb['nu_plug']:.3f}, |du/dy| across it {qb['g']:.3g} vs "
                f"largest {qb['gmax']:.3g}"
            )
        elif qb:
            f.measured += f". a20_L10.5: nu_max {qb['nu_max']:.3f}, no bin above nu_s"
    _judge(f, c1, c2, c3, labels=("nu > nu_m", "zero shear", "T > 0"))
    if a.name != "a20":
        f.why = _and(f.why, "measured at L = 10.5 R (L = 10 R jams)")
    elif a.mixed():
        f.why = _and(
            f.why,
            f"at L = 10 R only {len(a.used)} of {len(a.runs)} seeds flowed (the others jammed)",
        )
    return f


def eps_p(an: Analysis) -> Finding:
    f = Finding(
        "eps_p",
        "7",
        "lower eps_p gives blunter, more plug-like velocity profiles with "
        "higher solid fraction; the higher eps_p, the more dilated and deeper the flow",
        "over eps_p = 0.4, 0.6, 0.8: (i) nu_max decreases, (ii) the centre-of-mass "
        "height y_mass increases, (iii) the bluntness (u(y_90) - u(y_10)) / u_mean "
        "increases (a sharper profile) -- each monotonic",
    )
    cs = [an.flowing(n) for n in ("a30_ep0.4", "a30", "a30_ep0.8")]
    if None in cs:
        return _missing(f, "a30_ep0.4, a30, a30_ep0.8")
    nm = [c.value("nu_max") for c in cs]
    ym = [c.value("y_mass") for c in cs]
    bl = [c.value("bluntness") for c in cs]
    c1 = nm[0] > nm[1] > nm[2]
    c2 = ym[0] < ym[1] < ym[2]
    c3 = bl[0] < bl[1] < bl[2]
    f.measured = (
        f"nu_max {' / '.join(_f(x) for x in nm)}; y_mass "
        f"{' / '.join(_f(x) for x in ym)} R; bluntness "
        f"{' / '.join(_f(x) for x in bl)}; u_mean "
        f"{' / '.join(c.fmt('u_mean') for c in cs)}"
    )
    _judge(f, c1, c2, c3)
    return f


def eps_w(an: Analysis) -> Finding:
    f = Finding(
        "eps_w",
        "(text)",
        "the particle/wall coefficient of restitution eps_w has only a minor effect on the flow",
        "over eps_w = 0.6, 0.8, 1.0: u_mean within 10 % and nu_max within 0.05 of the "
        "eps_w = 0.8 case",
    )
    cs = [an.flowing(n) for n in ("a30_ew0.6", "a30", "a30_ew1.0")]
    if None in cs:
        return _missing(f, "a30_ew0.6, a30, a30_ew1.0")
    um = [c.value("u_mean") for c in cs]
    nm = [c.value("nu_max") for c in cs]
    du = max(abs(um[0] - um[1]), abs(um[2] - um[1])) / abs(um[1])
    dn = max(abs(nm[0] - nm[1]), abs(nm[2] - nm[1]))
    f.measured = (
        f"u_mean {' / '.join(c.fmt('u_mean') for c in cs)} "
        f"(largest change {100 * du:.1f} %); nu_max {' / '.join(_f(x) for x in nm)}"
    )
    ep = [an.flowing(n) for n in ("a30_ep0.4", "a30_ep0.8")]
    if None not in ep:
        de = max(abs(e.value("u_mean") - um[1]) for e in ep) / abs(um[1])
        f.measured += f"; for comparison eps_p 0.4/0.8 change u_mean by up to {100 * de:.0f} %"
    f.verdict = AGREE if du <= 0.10 and dn <= 0.05 else DISAGREE
    f.why = _outcomes(cs)
    return f


def _outcomes(cs: list[CaseResult]) -> str:
    """A note on the cases whose seeds ended in different states, and which were used."""
    notes = []
    for c in cs:
        if c.mixed():
            st = ", ".join(f"{k} {v}" for k, v in sorted(c.states().items()))
            notes.append(
                f"{c.name}: the seeds ended in different states ({st}); only the "
                f"{c.state} ones ({len(c.used)}) are compared"
            )
    return "; ".join(notes)


def depth(an: Analysis) -> Finding:
    f = Finding(
        "depth",
        "8",
        "the velocity variation across the depth increases with depth; "
        "the maximum solid fraction approaches a limiting value first attained by the "
        "10x4 flow; deeper flows extend the central region of roughly uniform solid "
        "fraction",
        "(i) u_max - u_slip increases 5x4 < 10x4 < 13x4; (ii) nu_max(5x4) < "
        "nu_max(10x4) and |nu_max(13x4) - nu_max(10x4)| <= 0.03; (iii) the region with "
        "nu >= 0.9 nu_max is thicker in 13x4 than in 10x4",
    )
    cs = [an.flowing(n) for n in ("a30_5x4", "a30", "a30_13x4")]
    if None in cs:
        return _missing(f, "a30_5x4, a30, a30_13x4")
    du = [c.value("u_max") - c.value("u_slip") for c in cs]
    nm = [c.value("nu_max") for c in cs]
    th = [float(((c.p2["nu"] >= 0.9 * c.value("nu_max")).sum()) * c.p2.width) for c in cs]
    c1 = du[0] < du[1] < du[2]
    c2 = nm[0] < nm[1] and abs(nm[2] - nm[1]) <= 0.03
    c3 = th[2] > th[1]
    f.measured = (
        f"u_max - u_slip {' / '.join(_f(x) for x in du)}; nu_max "
        f"{' / '.join(_f(x) for x in nm)}; uniform core "
        f"{' / '.join(f'{x:.0f}' for x in th)} R"
    )
    _judge(f, c1, c2, c3)
    return f


def type_b(an: Analysis) -> Finding:
    f = Finding(
        "type_b",
        "11",
        "Type B wall: no slip, the low solid fraction region next to the "
        "wall disappears, the temperature is low in the first layer and high in the "
        "next",
        "(i) u_slip / u_max <= 0.15; (ii) nu_wall >= 0.75 nu_max and above the "
        "Type A nu_wall; (iii) T(bin 0) < T(bin 1) by more than 2 standard errors",
    )
    b = an.flowing("b30", "b30_L10.5")
    a = an.flowing("a30")
    if b is None:
        return _missing(f, "b30, b30_L10.5")
    r = b.value("slip_ratio")
    c1 = r <= 0.15
    c2 = b.value("nu_wall") >= 0.75 * b.value("nu_max") and (
        a is None or b.value("nu_wall") > a.value("nu_wall")
    )
    t0, t1 = b.m.get("T_wall", (math.nan,) * 2), b.m.get("T_second", (math.nan,) * 2)
    c3 = (t1[0] - t0[0]) > 2 * math.hypot(t0[1], t1[1])
    f.measured = (
        f"{b.name}: slip ratio {b.fmt('slip_ratio', 2)}; nu_wall {b.fmt('nu_wall')} "
        f"vs nu_max {b.fmt('nu_max')} (Type A nu_wall "
        f"{a.fmt('nu_wall') if a else 'n/a'}); T first layer {_f(t0[0])} ± "
        f"{_f(t0[1], 2)}, second {_f(t1[0])} ± {_f(t1[1], 2)}"
    )
    _judge(f, c1, c2, c3)
    if b.name != "b30":
        f.why = _and(f.why, "measured at L = 10.5 R (L = 10 R jams)")
    return f


def omega(an: Analysis) -> Finding:
    f = Finding(
        "omega",
        "(text, Sec. 6)",
        "<omega> near a Type A wall is roughly one-half of "
        "the slip velocity; with Type B about one-half of the local shear rate, and so "
        "much smaller",
        "Type A: 0.3 <= -<omega>_wall R / u_slip <= 0.7; Type B: 0.25 <= -<omega>_wall "
        "/ (du/dy)_wall <= 0.75 with (du/dy)_wall = (u(bin 1) - u(bin 0)) / 2R, and "
        "|<omega>_wall| (B) < |<omega>_wall| (A)",
    )
    a = an.flowing("a30")
    b = an.flowing("b30", "b30_L10.5")
    if a is None or b is None:
        return _missing(f, "a30, b30 / b30_L10.5")
    ra = -a.value("omega_wall") / a.value("u_slip")
    rb = -b.value("omega_wall") / b.value("shear_wall")
    c1 = 0.3 <= ra <= 0.7
    c2 = 0.25 <= rb <= 0.75
    c3 = abs(b.value("omega_wall")) < abs(a.value("omega_wall"))
    f.measured = (
        f"A: <omega>_wall {a.fmt('omega_wall')}, u_slip {a.fmt('u_slip')}, ratio "
        f"{_f(ra, 2)}; B ({b.name}): <omega>_wall {b.fmt('omega_wall')}, (du/dy)_wall "
        f"{b.fmt('shear_wall')}, ratio {_f(rb, 2)}"
    )
    _judge(f, c1, c2, c3, labels=("Type A ratio", "Type B ratio", "B smaller"))
    return f


def period(an: Analysis) -> Finding:
    f = Finding(
        "L",
        "(text, Sec. 2)",
        "L/R of about 10 is sufficient: doubling L (and the number of particles) had little effect",
        "u_mean, nu_max, slip ratio and T_wall at 2 L and 4 L within 10 % (or 2 "
        "standard errors) of L = 10 R",
    )
    base = an.flowing("a30")
    others = [an.flowing(n) for n in ("a30_2L", "a30_4L")]
    if base is None or None in others:
        return _missing(f, "a30, a30_2L, a30_4L")
    parts, ok = [], True
    for key in ("u_mean", "nu_max", "slip_ratio", "T_wall"):
        v0, e0 = base.m[key]
        row = [f"{key} {_f(v0)}"]
        for o in others:
            v, e = o.m[key]
            rel = (v - v0) / abs(v0) if v0 else math.nan
            good = abs(rel) <= 0.10 or abs(v - v0) <= 2 * math.hypot(e0, e)
            ok &= bool(good)
            row.append(f"{_f(v)} ({100 * rel:+.0f} %)")
        parts.append(" -> ".join(row))
    f.measured = "; ".join(parts) + " (L, 2L, 4L)"
    f.verdict = AGREE if ok else DISAGREE
    if not ok:
        rel = []
        for key in ("u_mean", "nu_max", "slip_ratio", "T_wall"):
            v2, v4 = others[0].value(key), others[1].value(key)
            rel.append(abs(v4 - v2) / abs(v2) if v2 else math.nan)
        r24 = float(np.nanmax(rel))
        f.why = (
            f"the wider periods change the flow by more than 10 % (2 L and 4 L differ by "
            f"up to {100 * r24:.0f} %): in granflow L = 10 R is too short. A likely cause: "
            "a period of exactly five diameters is commensurate with rows of touching "
            "disks (the effect that jams the slow flows at L = 10 R), which constrains "
            "the floor layer; "
            + ("2 L = 20 R is long enough" if r24 <= 0.10 else "even 2 L is not fully converged")
        )
    return f


def jam(an: Analysis) -> Finding:
    f = Finding(
        "L10_jam",
        "5, 6, 11",
        "(granflow's check) the 20 deg Type A and 30 deg Type B "
        "flows at L = 10 R flow in the paper",
        "the runs at L = 10 R do not jam",
    )
    rows = []
    bad = False
    for n in ("a20", "b30", "a20_L10.5", "b30_L10.5"):
        c = an.get(n)
        if c is None:
            continue
        st = ", ".join(f"{k} {v}" for k, v in sorted(c.states().items()))
        rows.append(f"{n}: {st}")
        if n in ("a20", "b30") and c.states().get("jammed"):
            bad = True
    f.measured = "; ".join(rows)
    f.verdict = DISAGREE if bad else AGREE
    if bad:
        f.why = (
            "L = 10 R holds exactly five diameters: once the slow, dense flow orders, a "
            "row of five disks spans the period with no free length, locks, and the flow "
            "crystallizes (the engine's jam watchdog stops it). At L = 10.5 R (the paper "
            "says L/R 'about 10') the same flows keep flowing"
        )
    return f


def convergence(an: Analysis) -> Finding:
    f = Finding(
        "convergence",
        "(text, Sec. 2)",
        "the 30 deg runs are well converged; the 20 deg "
        "runs may still contain some small deceleration and the 40 deg runs some "
        "acceleration",
        "verdicts of the averaging windows: 30 deg steady in every "
        "seed; 40 deg accelerating; 20 deg steady or decelerating",
    )
    parts = []
    res = []
    for n, want in (
        ("a30", ("steady",)),
        ("a20_L10.5", ("steady", "decelerating")),
        ("a40", ("accelerating",)),
        ("a40_long", ("accelerating",)),
    ):
        c = an.get(n)
        if c is None:
            continue
        parts.append(f"{n}: " + ", ".join(f"{k} {v}" for k, v in sorted(c.states().items())))
        res.append(all(r.state in want for r in c.runs))
    long = an.get("a40_long")
    if long is not None and long.runs and long.runs[0].series is not None:
        s = long.runs[0].series
        parts.append(
            f"a40_long: <u> {s['u'][0]:.3g} -> {s['u'][-1]:.3g} over t = "
            f"{s['time'][-1]:.0f} sqrt(R/g)"
        )
    f.measured = "; ".join(parts)
    f.verdict = AGREE if res and all(res) else (PARTLY if any(res) else DISAGREE)
    f.why = (
        "at 40 deg granflow finds no steady state at all: the flow keeps accelerating and "
        "dilates into a saltating gas (see the u(t) figure), more than the paper's 'small "
        "acceleration'"
    )
    return f


def not_comparable(key: str, fig: str, claim: str, why: str) -> Callable[[Analysis], Finding]:
    def fn(an: Analysis) -> Finding:
        return Finding(key, fig, claim, "needs data that is not available", "-", UNTESTED, why)

    return fn


FINDINGS: tuple[Callable[[Analysis], Finding], ...] = (
    slip,
    nu_shape,
    t_wall,
    chi_rise,
    numax_angle,
    angle_layer,
    plug,
    eps_p,
    eps_w,
    depth,
    type_b,
    omega,
    period,
    jam,
    convergence,
    not_comparable(
        "fig9",
        "9",
        "Type A and Type B velocity profiles agree in magnitude and "
        "shape with Augenstein & Hogg's measurements",
        "the experimental points are not in the reference material; granflow's "
        "profiles are in Fig. 9",
    ),
    not_comparable(
        "fig10",
        "10",
        "the 3D-equivalent mass flow rate agrees with Ridgway & Rupp",
        "the experimental profile is not in the reference material; granflow's "
        "m3D profile is in Fig. 10",
    ),
    not_comparable(
        "fig11",
        "11",
        "Savage's theory predicts the solid fraction and the almost "
        "uniform temperature; the theories' velocities are more than twice the "
        "simulation's",
        "the theory profiles (Savage 1982, Ogawa et al. 1980) are a "
        "later issue; granflow's Type B profiles are in Fig. 11",
    ),
)


def evaluate(an: Analysis) -> list[Finding]:
    out = []
    for fn in FINDINGS:
        try:
            out.append(fn(an))
        except Exception as err:  # noqa: BLE001 - a broken finding must not lose the report
            out.append(
                Finding(
                    fn.__name__,
                    "?",
                    fn.__name__,
                    "-",
                    f"error: {err}",
                    UNTESTED,
                    "the evaluation failed",
                )
            )
    return out
