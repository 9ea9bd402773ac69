"""Steady state for the reproduction: where the start-up transient ends (MSER-5) and whether
the averaged window is steady, accelerating or decelerating (a batch-means trend test).

* MSER-5: K. P. White, "An effective truncation heuristic for bias reduction in simulation
  output", Simulation 69, 323-334 (1997); K. P. White, M. J. Cobb and S. C. Spratt, "A
  comparison of five steady-state truncation heuristics for simulation", Proc. 2000 Winter
  Simulation Conference, 755-760. The series is cut into batches of 5; the truncation d
  minimizes ``sum_{i>d} (Z_i - mean_d)^2 / (n - d)^2`` over d <= n/2; a minimum at (or next
  to) n/2 means the run is too short to tell, i.e. the transient may not be over.
* Trend: the window is cut into ``batches`` equal-time batches; the batch means of the mean
  velocity are fitted by a straight line (ordinary least squares). The verdict is
  ``accelerating`` (``decelerating``) if the slope is positive (negative), more than 3
  standard errors from zero, *and* the fitted change over the window exceeds ``tolerance``
  (5 %) of the mean; otherwise ``steady``. The paper reports that its 20 deg runs may still
  have decelerated and its 40 deg runs accelerated (Section 2).

>>> import numpy as np
>>> t = np.linspace(0, 100, 2001)
>>> trend_verdict(t, 10 + 0.5 * t)["verdict"]
'accelerating'
>>> rng = np.random.default_rng(0)
>>> trend_verdict(t, 10 + rng.normal(size=t.size))["verdict"]
'steady'
>>> 90 <= mser5(np.r_[np.linspace(0, 10, 100), 10 + rng.normal(size=900)]) <= 120
True
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["mser5", "trend_verdict"]


def mser5(x: np.ndarray, batch: int = 5) -> int:
    """Truncation index (in samples) of the MSER-``batch`` heuristic; ``len(x)`` (truncate
    everything) if the series is too short (fewer than 4 batches)."""
    x = np.asarray(x, dtype=float)
    nb = len(x) // batch
    if nb < 4:
        return len(x)
    z = x[: nb * batch].reshape(nb, batch).mean(axis=1)
    # suffix sums for sum of squared deviations of z[d:]
    rev = z[::-1]
    s1 = np.cumsum(rev)[::-1]
    s2 = np.cumsum(rev * rev)[::-1]
    cnt = np.arange(nb, 0, -1, dtype=float)
    ssd = s2 - s1 * s1 / cnt
    stat = ssd / cnt**2
    dmax = nb // 2
    d = int(np.argmin(stat[: dmax + 1]))
    return d * batch


def trend_verdict(
    t: np.ndarray, x: np.ndarray, batches: int = 10, tolerance: float = 0.05, sigmas: float = 3.0
) -> dict:
    """The trend of ``x(t)`` over the window ``t[0] .. t[-1]`` (see the module docstring).
    Returns ``verdict``, ``slope`` and ``slope_err`` (units of x per unit time), the
    relative ``drift`` (fitted change over the window / mean), ``mean`` and ``batches``."""
    t = np.asarray(t, dtype=float)
    x = np.asarray(x, dtype=float)
    good = np.isfinite(t) & np.isfinite(x)
    t, x = t[good], x[good]
    out = {
        "verdict": "unknown",
        "slope": math.nan,
        "slope_err": math.nan,
        "drift": math.nan,
        "mean": float(np.mean(x)) if len(x) else math.nan,
        "batches": 0,
        "t0": float(t[0]) if len(t) else math.nan,
        "t1": float(t[-1]) if len(t) else math.nan,
    }
    if len(t) < 2 * batches or not t[-1] > t[0]:
        return out
    edges = np.linspace(t[0], t[-1], batches + 1)
    idx = np.clip(np.searchsorted(edges, t, side="right") - 1, 0, batches - 1)
    cnt = np.bincount(idx, minlength=batches)
    keep = cnt > 0
    tb = np.bincount(idx, weights=t, minlength=batches)[keep] / cnt[keep]
    xb = np.bincount(idx, weights=x, minlength=batches)[keep] / cnt[keep]
    nb = len(tb)
    if nb < 4:
        return out
    A = np.vstack([tb - tb.mean(), np.ones(nb)]).T
    coef, *_ = np.linalg.lstsq(A, xb, rcond=None)
    resid = xb - A @ coef
    s2 = float(resid @ resid) / (nb - 2)
    se = math.sqrt(s2 / float(((tb - tb.mean()) ** 2).sum()))
    slope = float(coef[0])
    mean = float(np.mean(x))
    drift = slope * (t[-1] - t[0]) / abs(mean) if mean != 0 else math.inf
    significant = abs(slope) > sigmas * se and abs(drift) > tolerance
    verdict = "steady" if not significant else ("accelerating" if slope > 0 else "decelerating")
    out.update(
        verdict=verdict, slope=slope, slope_err=se, drift=float(drift), mean=mean, batches=nb
    )
    return out
