"""The result record of a validation check, the pass rule, and block-averaged errors."""

from __future__ import annotations

import math
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
from scipy import stats

__all__ = [
    "CheckResult",
    "compare",
    "skipped",
    "blocking_stderr",
    "block_means",
    "full_scale",
    "scaled_full_suite",
    "replica_mean",
    "t_factor",
]

_FULL_SCALE = [1.0]


def full_scale() -> float:
    """Factor applied to the run lengths (not N) of the full suite; 1 unless changed by
    :func:`scaled_full_suite` (the slow tests use GRANFLOW_SLOW_SCALE)."""
    return _FULL_SCALE[0]


@contextmanager
def scaled_full_suite(scale: float):
    """Run the full-size checks with their run lengths (collisions, times, replicas)
    multiplied by ``scale`` (e.g. 0.25 for a bounded CI run)."""
    old = _FULL_SCALE[0]
    _FULL_SCALE[0] = float(scale)
    try:
        yield
    finally:
        _FULL_SCALE[0] = old


@dataclass
class CheckResult:
    """What one check measured and whether it passed.

    ``passed`` is ``None`` when the check could not run (``status == "skip"``, e.g. the
    measurement package is missing); a skipped check is not a pass.
    ``tolerance`` states the rule in words; ``allowance`` is the systematic allowance it
    uses (in the units of ``value``), ``k_sigma`` the statistical multiplier.
    """

    name: str
    quantity: str
    reference: float
    source: str
    value: float
    stderr: float
    tolerance: str
    passed: bool | None
    n_particles: int
    note: str = ""
    basis: str = ""  # where the allowance comes from
    allowance: float = 0.0
    k_sigma: float = 3.0
    size_sensitive: bool = False
    group: str = ""
    seconds: float = 0.0
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def status(self) -> str:
        return "skip" if self.passed is None else ("pass" if self.passed else "fail")

    @property
    def deviation(self) -> float:
        """``value - reference``."""
        return self.value - self.reference

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["status"] = self.status
        return d


def compare(
    name: str,
    quantity: str,
    value: float,
    stderr: float,
    reference: float,
    source: str,
    allowance: float,
    n_particles: int,
    why: str = "",
    k_sigma: float = 3.0,
    **kw: Any,
) -> CheckResult:
    """The standard rule: pass iff ``|value - reference| <= max(k_sigma * stderr,
    allowance)``. ``allowance`` is the systematic allowance (same units as ``value``) and
    ``why`` says where it comes from. A NaN value or error fails."""
    dev = abs(value - reference)
    bound = max(k_sigma * stderr if math.isfinite(stderr) else 0.0, allowance)
    ok = bool(math.isfinite(value) and math.isfinite(reference) and dev <= bound)
    if stderr > 0 and math.isfinite(stderr):
        rule = f"|d|≤max({k_sigma:g}σ, {allowance:.2g})" if allowance > 0 else f"|d|≤{k_sigma:g}σ"
    else:
        rule = f"|d|≤{allowance:.2g}"
    return CheckResult(
        name=name,
        quantity=quantity,
        reference=float(reference),
        source=source,
        value=float(value),
        stderr=float(stderr),
        tolerance=rule,
        passed=ok,
        n_particles=int(n_particles),
        allowance=float(allowance),
        k_sigma=k_sigma,
        basis=why,
        **kw,
    )


def skipped(
    name: str,
    quantity: str,
    reason: str,
    source: str = "",
    reference: float = math.nan,
    n_particles: int = 0,
    **kw: Any,
) -> CheckResult:
    """A check that could not run (``passed = None``)."""
    return CheckResult(
        name=name,
        quantity=quantity,
        reference=reference,
        source=source,
        value=math.nan,
        stderr=math.nan,
        tolerance="-",
        passed=None,
        n_particles=n_particles,
        note=reason,
        **kw,
    )


# --------------------------------------------------------------------------- errors
def block_means(x: np.ndarray, n_blocks: int) -> np.ndarray:
    """Means of ``n_blocks`` consecutive equal blocks of ``x`` (the tail is dropped)."""
    x = np.asarray(x, dtype=float)
    m = len(x) // n_blocks
    if m < 1:
        raise ValueError(f"block_means: {len(x)} values cannot make {n_blocks} blocks")
    return x[: m * n_blocks].reshape(n_blocks, m).mean(axis=1)


def blocking_stderr(x: np.ndarray, alpha: float = 0.01) -> float:
    """Standard error of the mean of a correlated, stationary series ``x``.

    The blocking method of Flyvbjerg & Petersen, J. Chem. Phys. 91, 461 (1989): the series
    is halved repeatedly by averaging neighbours; the variance of the mean estimated at
    each level rises until the blocks are longer than the correlation time, then stays
    flat. The level is chosen automatically by the test of M. Jonsson, "Standard error
    estimation by an automated blocking method", Phys. Rev. E 98, 043304 (2018): the first
    level whose remaining autocorrelation statistic ``M_k`` is below the chi^2 quantile
    ``1 - alpha`` (df = number of levels left). The series is truncated to the last
    ``2^d`` values (the first ones are the nearest to the transient). If no level passes,
    the largest-block estimate is returned (conservative).

    >>> rng = np.random.default_rng(0)
    >>> round(blocking_stderr(rng.normal(size=4096)) * 64, 1)   # iid: 1/sqrt(4096)
    1.0
    """
    x = np.asarray(x, dtype=float)
    d = int(math.floor(math.log2(len(x)))) if len(x) >= 2 else 0
    if d < 3:
        return float(np.std(x, ddof=1) / math.sqrt(len(x))) if len(x) > 1 else math.nan
    x = x[len(x) - 2**d :]
    mu = x.mean()
    s = np.zeros(d)
    gamma = np.zeros(d)
    for i in range(d):
        n = len(x)
        gamma[i] = np.sum((x[:-1] - mu) * (x[1:] - mu)) / n
        s[i] = np.var(x)
        x = 0.5 * (x[0::2] + x[1::2])
    with np.errstate(divide="ignore", invalid="ignore"):
        terms = np.where(s > 0, (gamma / s) ** 2, 0.0) * 2.0 ** np.arange(d, 0, -1)
    M = np.cumsum(terms[::-1])[::-1]
    q = stats.chi2.ppf(1.0 - alpha, np.arange(1, d + 1))[::-1]
    k = d - 1
    for i in range(d):
        if M[i] < q[i]:
            k = i
            break
    # keep at least 8 blocks at the chosen level
    k = min(k, d - 3)
    return float(math.sqrt(s[k] / 2 ** (d - k)))


def ratio_stderr(num: np.ndarray, den: np.ndarray) -> tuple[float, float]:
    """``sum(num)/sum(den)`` over equal blocks and its standard error (delta method on the
    blocked series ``num - r den``, which handles correlation between the two)."""
    num = np.asarray(num, float)
    den = np.asarray(den, float)
    r = float(num.sum() / den.sum())
    resid = num - r * den
    se = blocking_stderr(resid) / float(den.mean())
    return r, se


# --------------------------------------------------------------------------- replicas
def t_factor(dof: int, k_sigma: float = 3.0) -> float:
    """The multiplier of a standard error estimated from ``dof + 1`` independent replicas
    that gives the false-alarm rate of ``k_sigma`` for a known error: the Student-t
    quantile with ``dof`` degrees of freedom at the two-sided tail probability of
    ``k_sigma`` Gaussian sigmas (0.27 % for 3). 4.53 for 8 replicas, 9.22 for 4.

    >>> round(t_factor(7), 2), round(t_factor(10**6), 2)
    (4.53, 3.0)
    """
    p = 2.0 * stats.norm.sf(k_sigma)
    return float(stats.t.isf(p / 2.0, dof))


def replica_mean(values) -> tuple[float, float, int]:
    """``(mean, stderr, dof)`` of independent replicas (one value per seed): the error from
    their spread, ``std(ddof=1)/sqrt(n)``, with ``n - 1`` degrees of freedom. Unlike the
    blocking error of one run it needs no assumption on how far the run's correlations
    reach (a slow mode, an unfinished transient and too few blocks all show up as spread)."""
    v = np.asarray(values, dtype=float)
    if len(v) < 2:
        return float(v.mean()) if len(v) else math.nan, math.nan, 0
    return float(v.mean()), float(v.std(ddof=1) / math.sqrt(len(v))), len(v) - 1
