"""Standard errors of time averages of correlated data: blocking (Flyvbjerg & Petersen 1989)
with the automated choice of the block size of Jonsson (2018).

A time average over ``n`` correlated samples has a variance larger than ``var(x)/n`` by the
statistical inefficiency ``g = 1 + 2 sum_k rho(k)``. The blocking transformation of

    H. Flyvbjerg and H. G. Petersen, "Error estimates on averages of correlated data",
    J. Chem. Phys. 91, 461-466 (1989)

replaces the series by the means of consecutive pairs, again and again; the naive
variance of the mean, ``s_j / (n_j - 1)``, grows with the level ``j`` until the blocks are
longer than the correlation time and then stays on a plateau, which is the variance of the
mean. The plateau is found with the test of

    M. Jonsson, "Standard error estimation by an automated blocking method",
    Phys. Rev. E 98, 043304 (2018):

``M_j = sum_{l >= j} n_l (gamma_l / s_l)^2`` (``gamma_l`` the lag-1 autocovariance,
``s_l`` the variance at level ``l``) is chi-squared with ``d - j`` degrees of freedom once
the blocks at level ``j`` are uncorrelated; the first level with ``M_j`` below the 99 %
quantile is taken. (Jonsson indexes the quantile table by ``j``; we use ``d - j`` degrees
of freedom, the number of terms in ``M_j``, as his derivation gives.)

A run only a few correlation times long leaves too few blocks at the top levels for the
test to see that the curve is still rising, and the error comes out too small. For the
steady-state analysis of a flow's mean velocity (slow, exponentially decaying
correlations) the error can therefore be floored at AR(1) estimates (``ar1_floor``): at
every blocking level ``j`` with at least :data:`AR1_MIN_BLOCKS` blocks,
``s_j/(n_j - 1) (1 + rho_j)/(1 - rho_j)``, ``rho_j`` the lag-1 autocorrelation of the
blocked series, and the largest of them is the floor (:func:`ar1_error` says why every
level). It is off for the profiles: fluxes such as a stress or a wall impulse rate add up to a
conserved quantity's change (their long-time variance falls like 1/T^2), and the floor
would overstate their errors several times.

Ratios and other smooth functions of averages (a particle-weighted mean is ``sum w u /
sum w``, a temperature ``<u^2> - <u>^2``) get their error from the linearized series
``z_b = grad F . (a_b - a)`` of the block means ``a_b`` (the delta method), computed by a
complex step, and blocked like any other series (:func:`delta_error`).

:class:`BlockAccumulator` keeps a bounded number of block sums of a vector-valued sample
stream (at most ``max_blocks``; when full, neighbours are merged and the block length
doubles), so a run of any length costs fixed memory and its errors come out at the end.

>>> rng = np.random.default_rng(0)
>>> x = rng.normal(size=2**14)
>>> ba = BlockAverage().compute(x)
>>> bool(abs(ba.error * np.sqrt(len(x)) - 1.0) < 0.1)
True
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from scipy.stats import chi2

from ..errors import NotComputedError

__all__ = [
    "AR1_MIN_BLOCKS",
    "BlockAccumulator",
    "BlockAverage",
    "NotComputedError",
    "ar1_error",
    "blocking_error",
    "blocking_levels",
    "delta_error",
]


def blocking_levels(x: np.ndarray, min_blocks: int = 4):
    """Flyvbjerg-Petersen blocking of ``x`` along axis 0 (any trailing shape).

    Returns ``(n, s, gamma)``: per level the number of blocks ``n_j`` (1-d int array), the
    variance ``s_j`` (ddof 0) and the lag-1 autocovariance ``gamma_j`` of the blocked series
    (arrays of shape ``(levels, *x.shape[1:])``). An odd element is dropped at each level.
    """
    x = np.asarray(x, dtype=float)
    ns, ss, gs = [], [], []
    while x.shape[0] >= min_blocks:
        n = x.shape[0]
        mu = x.mean(axis=0)
        d = x - mu
        ss.append((d * d).mean(axis=0))
        gs.append((d[:-1] * d[1:]).sum(axis=0) / n)
        ns.append(n)
        m = n // 2
        x = 0.5 * (x[0 : 2 * m : 2] + x[1 : 2 * m : 2])
    if not ns:
        shape = x.shape[1:]
        return np.zeros(0, dtype=int), np.zeros((0, *shape)), np.zeros((0, *shape))
    return np.array(ns), np.array(ss), np.array(gs)


#: The AR(1) floor uses the blocking levels with at least this many blocks (fewer make the
#: lag-1 autocorrelation too noisy: the floor is the largest of the levels' estimates).
AR1_MIN_BLOCKS = 16


def ar1_error(
    n: np.ndarray, s: np.ndarray, gamma: np.ndarray, min_blocks: int = AR1_MIN_BLOCKS
) -> np.ndarray:
    """The AR(1) floor of the standard error of the mean from the blocking levels
    ``(n, s, gamma)`` of :func:`blocking_levels`: the largest, over the levels with at
    least ``min_blocks`` blocks, of ``sqrt(s_j/(n_j - 1) (1 + rho_j)/(1 - rho_j))`` with
    ``rho_j = gamma_j/s_j`` the lag-1 autocorrelation of level ``j`` (clipped to [0, 0.999999]).

    Why every level: until this floor used level 0 only (the series as sampled) it was
    blind to a slow component under a fast one. The mean velocity of the paper's 10x4
    chute at 25 deg (L = 10.5 R) has a fast part (~10 % of its variance, gone within
    1 sqrt(R/g)) on top of a slow one (~50 sqrt(R/g)); its integrated correlation time is
    ~45 sqrt(R/g) (24 runs of 4800 sqrt(R/g), both event queues), while the level-0 AR(1)
    estimate, dominated by the fast part, gave ~14: the trend test's slope errors over
    windows of 900 sqrt(R/g) were 1.3-1.6 times too small (rms of slope/error over 120
    windows of steady flow; 2-10 % of them had |slope| > 3 errors). With every level the
    rms is 1.0-1.25 (0-2 %); see :mod:`granflow.measure.steady` for shorter windows. The
    lag-1 estimates are not corrected for their O(1/n) bias (which would matter for the
    few-block levels): a correction made the residuals of a curved run-away (the 30 deg
    chute's acceleration) look like noise correlated over the whole window."""
    n = np.asarray(n)
    out = np.zeros(s.shape[1:])
    for j in range(len(n)):
        nj = int(n[j])
        if nj < max(min_blocks, 2):
            continue
        sj = s[j]
        with np.errstate(divide="ignore", invalid="ignore"):
            r = np.where(sj > 0, gamma[j] / np.where(sj > 0, sj, 1.0), 0.0)
            r = np.clip(r, 0.0, 0.999999)
            var = np.where(sj > 0, sj / (nj - 1) * (1 + r) / (1 - r), 0.0)
        out = np.fmax(out, np.sqrt(var))
    return out


def blocking_error(
    x: np.ndarray,
    min_blocks: int = 4,
    quantile: float = 0.99,
    return_level: bool = False,
    ar1_floor: bool = False,
):
    """Standard error of the mean of ``x`` along axis 0 (columns independently), from
    blocking with Jonsson's automated level choice. Constant columns get 0; fewer than
    ``min_blocks`` samples give NaN. With ``return_level`` also returns the chosen level
    per column and whether the test passed (False: use more data; the largest blocks'
    estimate is returned then). ``ar1_floor``: never below the AR(1) floor of
    :func:`ar1_error` (see the module docstring)."""
    x = np.asarray(x, dtype=float)
    shape = x.shape[1:]
    n, s, g = blocking_levels(x, min_blocks)
    if len(n) == 0:
        err = np.full(shape, np.nan)
        if return_level:
            return err, np.zeros(shape, dtype=int), np.zeros(shape, dtype=bool)
        return err
    d = len(n)
    with np.errstate(divide="ignore", invalid="ignore"):
        r = np.where(s > 0, g / np.where(s > 0, s, 1.0), 0.0)
    terms = n.reshape((d,) + (1,) * len(shape)) * r * r
    m_stat = np.cumsum(terms[::-1], axis=0)[::-1]
    q = chi2.ppf(quantile, np.arange(d, 0, -1)).reshape((d,) + (1,) * len(shape))
    ok = m_stat < q
    passed = ok.any(axis=0)
    level = np.where(passed, np.argmax(ok, axis=0), d - 1)
    s_sel = np.take_along_axis(s, level[None, ...], axis=0)[0]
    n_sel = n[level]
    err = np.sqrt(s_sel / np.maximum(n_sel - 1, 1))
    # guard from below: AR(1) estimates, g = (1 + rho)/(1 - rho), at every level with enough
    # blocks. It matters when the run is only a few correlation times long: then the top
    # blocking levels have too few blocks for Jonsson's test to see that the curve is
    # still rising.
    if ar1_floor:
        err = np.fmax(err, ar1_error(n, s, g))
    if return_level:
        return err, level, passed
    return err


def delta_error(
    F: Callable[[np.ndarray], np.ndarray],
    mean: np.ndarray,
    block_means: np.ndarray,
    min_blocks: int = 4,
) -> np.ndarray:
    """Standard error of ``F(mean)`` where ``mean`` is the average of the samples and
    ``block_means`` (``nb`` rows, same trailing shape) the means of consecutive equal
    blocks of them: blocking of the linearized series ``dF(mean)[a_b - mean]``.

    ``F`` must be written with numpy operations that accept complex input (it is
    differentiated by a complex step, exact to rounding), acting on the trailing axes
    (``F(S)`` for ``S`` of shape ``(..., *mean.shape)``)."""
    mean = np.asarray(mean, dtype=float)
    a = np.asarray(block_means, dtype=float)
    if a.shape[0] < min_blocks:
        val = np.asarray(F(mean))
        return np.full(val.shape, np.nan)
    h = 1e-30
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        z = np.imag(F(mean[None, ...] + 1j * h * (a - mean[None, ...]))) / h
    z = np.where(np.isfinite(z), z, np.nan)
    err = blocking_error(np.nan_to_num(z), min_blocks)
    bad = np.isnan(z).any(axis=0)
    return np.where(bad, np.nan, err)


class BlockAverage:
    """Mean and standard error of one time series, freud style.

    >>> ba = BlockAverage().compute(np.arange(8.0))
    >>> ba.mean
    3.5
    """

    def __init__(
        self, min_blocks: int = 4, quantile: float = 0.99, ar1_floor: bool = False
    ) -> None:
        self.min_blocks = min_blocks
        self.quantile = quantile
        self.ar1_floor = ar1_floor
        self._x: np.ndarray | None = None

    def compute(self, x) -> BlockAverage:
        x = np.asarray(x, dtype=float).ravel()
        self._x = x
        self._n, self._s, self._g = blocking_levels(x[:, None], self.min_blocks)
        err, lev, ok = blocking_error(
            x[:, None], self.min_blocks, self.quantile, True, self.ar1_floor
        )
        self._err, self._level, self._ok = float(err[0]), int(lev[0]), bool(ok[0])
        return self

    def _need(self) -> np.ndarray:
        if self._x is None or len(self._x) == 0:
            raise NotComputedError("BlockAverage: call compute(x) first")
        return self._x

    @property
    def mean(self) -> float:
        return float(self._need().mean())

    @property
    def error(self) -> float:
        """Standard error of the mean (the plateau of the blocking curve)."""
        self._need()
        return self._err

    @property
    def errors(self) -> np.ndarray:
        """The blocking curve: naive standard error ``sqrt(s_j/(n_j - 1))`` per level."""
        self._need()
        return np.sqrt(self._s[:, 0] / np.maximum(self._n - 1, 1))

    @property
    def errors_err(self) -> np.ndarray:
        """Uncertainty of each point of the blocking curve, ``err_j / sqrt(2 (n_j - 1))``."""
        return self.errors / np.sqrt(2 * np.maximum(self._n - 1, 1))

    @property
    def level(self) -> int:
        """The blocking level chosen (block length ``2**level`` samples)."""
        self._need()
        return self._level

    @property
    def converged(self) -> bool:
        """False if no level passed Jonsson's test (the series is too short)."""
        self._need()
        return self._ok

    @property
    def statistical_inefficiency(self) -> float:
        """``g = n err^2 / var(x)``: samples per independent sample (>= 1 up to noise)."""
        x = self._need()
        v = x.var()
        return float(len(x) * self._err**2 / v) if v > 0 else 1.0

    @property
    def correlation_time(self) -> float:
        """Integrated correlation time in samples, ``(g - 1)/2``."""
        return max(0.0, (self.statistical_inefficiency - 1.0) / 2.0)


class BlockAccumulator:
    """Online block sums of a stream of samples of fixed shape ``(..., k)``; the last axis
    (strips) may grow. Keeps at most ``max_blocks`` complete blocks of ``block_size``
    samples (merging neighbours and doubling the length when full) plus the current one.

    A writer adds a sample either with :meth:`add` or by adding into :attr:`current`
    directly and calling :meth:`commit`.
    """

    def __init__(self, shape: tuple[int, ...], max_blocks: int = 256) -> None:
        if max_blocks < 8 or max_blocks % 2:
            raise ValueError("max_blocks must be even and >= 8")
        self.max_blocks = max_blocks
        self.shape = tuple(shape)
        self.blocks = np.zeros((max_blocks, *self.shape))
        self.current = np.zeros(self.shape)
        self.nblocks = 0
        self.block_size = 1
        self.n_current = 0
        self.n_samples = 0

    def reset(self) -> None:
        self.blocks[:] = 0.0
        self.current[:] = 0.0
        self.nblocks = 0
        self.block_size = 1
        self.n_current = 0
        self.n_samples = 0

    def grow(self, k: int) -> None:
        """Make the last axis at least ``k`` long (new entries zero)."""
        k0 = self.shape[-1]
        if k <= k0:
            return
        pad = [(0, 0)] * (len(self.shape) - 1) + [(0, k - k0)]
        self.current = np.pad(self.current, pad)
        self.blocks = np.pad(self.blocks, [(0, 0)] + pad)
        self.shape = self.current.shape

    def add(self, x: np.ndarray) -> None:
        self.current += x
        self.commit()

    def commit(self) -> None:
        """Count one sample that has been added into :attr:`current`."""
        self.n_current += 1
        self.n_samples += 1
        if self.n_current == self.block_size:
            self.blocks[self.nblocks] = self.current
            self.nblocks += 1
            self.current[...] = 0.0
            self.n_current = 0
            if self.nblocks == self.max_blocks:
                h = self.max_blocks // 2
                self.blocks[:h] = self.blocks[0::2] + self.blocks[1::2]
                self.blocks[h:] = 0.0
                self.nblocks = h
                self.block_size *= 2

    @property
    def total(self) -> np.ndarray:
        return self.blocks[: self.nblocks].sum(axis=0) + self.current

    @property
    def mean(self) -> np.ndarray:
        """Mean per sample (all samples, including the incomplete block)."""
        if self.n_samples == 0:
            raise NotComputedError("no samples accumulated")
        return self.total / self.n_samples

    @property
    def block_means(self) -> np.ndarray:
        """Means of the complete blocks, shape ``(nblocks, *shape)``."""
        return self.blocks[: self.nblocks] / self.block_size

    def error(self, F: Callable[[np.ndarray], np.ndarray] | None = None) -> np.ndarray:
        """Standard error of ``F(mean)`` (default: of the mean itself)."""
        if F is None:
            return blocking_error(self.block_means)
        return delta_error(F, self.mean, self.block_means)

    # -- checkpointing ---------------------------------------------------------------
    def state_dict(self, prefix: str) -> dict:
        return {
            f"{prefix}blocks": self.blocks[: self.nblocks].copy(),
            f"{prefix}current": self.current.copy(),
            f"{prefix}block_size": int(self.block_size),
            f"{prefix}n_current": int(self.n_current),
            f"{prefix}n_samples": int(self.n_samples),
        }

    def load_state_dict(self, d: dict, prefix: str) -> None:
        cur = np.asarray(d[f"{prefix}current"], dtype=float)
        self.shape = cur.shape
        self.current = cur.copy()
        b = np.asarray(d[f"{prefix}blocks"], dtype=float).reshape((-1, *self.shape))
        self.blocks = np.zeros((self.max_blocks, *self.shape))
        self.blocks[: len(b)] = b
        self.nblocks = len(b)
        self.block_size = int(d[f"{prefix}block_size"])
        self.n_current = int(d[f"{prefix}n_current"])
        self.n_samples = int(d[f"{prefix}n_samples"])
