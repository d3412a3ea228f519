"""Gottwald–Melbourne 0-1 test for chaos (correlation method), on one or several observables.

The test turns a scalar observable :math:`\\phi(j)`, :math:`j = 1..N` into a
two-dimensional "random walk" and asks whether it diffuses (chaos, K ≈ 1) or
stays bounded (periodic or quasiperiodic, K ≈ 0).  References: Gottwald &
Melbourne, Proc. R. Soc. A 460, 603 (2004) (the test), and "On the
implementation of the 0-1 test for chaos", SIAM J. Appl. Dyn. Syst. 8, 129
(2009) (the modified mean square displacement, the correlation method, the
random :math:`c` and the median over :math:`c` used here).

Definitions
-----------
The observable is first centred, :math:`\\tilde\\phi(j) = \\phi(j) - \\bar\\phi`.
For a frequency :math:`c \\in (\\pi/5, 4\\pi/5)`

.. math::
    p_c(n) = \\sum_{j=1}^{n} \\tilde\\phi(j)\\cos(jc), \\qquad
    q_c(n) = \\sum_{j=1}^{n} \\tilde\\phi(j)\\sin(jc),

and the mean square displacement (averaged over the :math:`N-n` available pairs)

.. math::
    M_c(n) = \\frac{1}{N-n}\\sum_{j=1}^{N-n}
             [p_c(j+n)-p_c(j)]^2 + [q_c(j+n)-q_c(j)]^2,
    \\qquad n = 1..n_{cut},\\ n_{cut} = N/10.

Why the mean is removed
-----------------------
With the raw :math:`\\phi = \\tilde\\phi + \\mu` the increment of the walk is
:math:`\\sum_k \\tilde\\phi(k) e^{ikc} + \\mu\\sum_k e^{ikc}`.  The square of the
second sum is the oscillatory term :math:`\\mu^2 (1-\\cos nc)/(1-\\cos c)`
that Gottwald and Melbourne subtract in their *modified* displacement
:math:`D_c(n)`, but the cross term
:math:`2\\mu\\,\\mathrm{Re}\\sum\\tilde\\phi(k)e^{ikc}\\sum e^{-ikc}` does not
average out over a finite record: it is of relative size
:math:`\\mu/(\\sigma\\sqrt n)` against the diffusive growth
:math:`\\sim\\sigma^2 n`.  On the logistic map with :math:`\\mu/\\sigma \\approx
280` it brought K from 0.998 down to 0.63.  Centring removes both terms at
once; what is left of the true mean is the sampling error
:math:`O(\\sigma/\\sqrt N)`, whose contribution :math:`O(\\sigma^2/N)` is
negligible, so :math:`M_c` of the centred data *is* the modified displacement.

Regularisation term
-------------------
For perfectly regular data :math:`M_c(n)` can be (numerically) constant, and
the correlation below is then 0/0.  A small, reproducible noise term is added,

.. math:: \\tilde D_c(n) = M_c(n) + \\alpha\\,\\sigma_\\phi^2\\,\\eta_n, \\qquad
          \\eta_n \\sim U(-\\tfrac12, \\tfrac12),

with :math:`\\sigma_\\phi^2` the variance of the observable and a default
:math:`\\alpha = 10^{-6}`: negligible against the linear growth
:math:`M_c(n) \\approx 2\\sigma_\\phi^2 n` of a chaotic signal and against the
bounded oscillation of a regular one, but it turns the degenerate case into
K ≈ 0 instead of NaN.

Correlation method and the median over c
----------------------------------------
.. math::
    K_c = \\operatorname{corr}(\\xi, \\Delta), \\quad
    \\xi = (1, .., n_{cut}),\\ \\Delta = (\\tilde D_c(1), .., \\tilde D_c(n_{cut})),

and :math:`K = \\operatorname{median}_c K_c` over :math:`N_c` (default 100)
values of :math:`c` drawn uniformly from :math:`(\\pi/5, 4\\pi/5)` with a
seeded generator.  The median suppresses the isolated resonant values of
:math:`c` (near a frequency present in :math:`\\phi`) at which even regular
data give :math:`K_c` near 1; the interval keeps away from :math:`c = 0` and
:math:`c = \\pi`, where every signal resonates with its mean or its
alternating part.

Stroboscopic samples, not oversampled ones
------------------------------------------
:math:`K_c` measures whether the observable has a continuous power spectrum
at the frequency :math:`c` [rad/sample] (Gottwald & Melbourne 2009).  A flow
sampled much faster than its own time scales (an "oversampled" record, e.g.
many samples per forcing period) has nearly all its power at frequencies
below :math:`\\pi/5`: its diffusion at :math:`c` is then invisible beside the
bounded oscillations of that low-frequency power, and chaotic data come out
with K near 0.  For a forced system use one sample per forcing period (the
stroboscopic section).

The check is the fraction :math:`f_{low}` of the variance of
:math:`\\tilde\\phi` that the periodogram puts below the band of :math:`c`,
at :math:`0 < \\omega < c_1` (:func:`spectral_fraction`).  White noise has
:math:`f_{low} = 1/5` (the width :math:`\\pi/5` over :math:`\\pi`).
Measured on chaotic flows sampled ever faster: the Lorenz system's x with
sampling steps 0.2, 0.1, 0.05 gives :math:`f_{low}` = 0.52, 0.77, 0.96 and
K = 0.999, 0.998, 0.41 (N = 2000); the Duffing oscillator
:math:`\\ddot x + 0.25\\dot x - x + x^3 = 0.4\\cos t` sampled 1, 5, 10, 20
times per period gives :math:`f_{low}` = 0.14, 0.57, 0.85, 0.995 and
K = 0.998, 0.985, 0.42, -0.05 (N = 1000).  K is right up to
:math:`f_{low} \\approx 0.8` and wrong from 0.85; above
:data:`DEFAULT_LOW_FREQUENCY_MAX` (0.7, below the first failure with a margin)
the result has status ``"oversampled"`` (or is refused with ``strict=True``):
K is then not evidence either way.  Periodic signals whose lines lie in or
above the band (period 2 has its line at :math:`\\pi`) have :math:`f_{low} = 0`
and are not flagged.  The remedy for a flagged record is to sample more
sparsely (or record longer), not to trust K.

Several observables
-------------------
:func:`zero_one_test_multi` runs the test on each column of a
(samples × observables) array with the same :math:`c` values and combines
them by the **maximum** of K over the usable observables (status ``"ok"``).
Reason: every observable of a regular (periodic or quasiperiodic) attractor is
itself regular, so regular data give K ≈ 0 on every column and the maximum
stays near 0; chaos, on the other hand, can sit in a component with a small
share of the variance while another, regular, component dominates, and a
median or a first principal component then hides it.  The price of the
maximum is that each additional observable is one more chance of a sampling
fluctuation of K, so pass a few meaningful observables (e.g.
:func:`principal_observables`: the leading principal components above the
noise), not hundreds, and never columns that are pure noise (noise diffuses:
K ≈ 1).

:math:`M_c(n)` is computed for all :math:`n` at once with an FFT
autocorrelation, :math:`O(N\\log N)` per :math:`c`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gearbif.model.case import CaseError

__all__ = [
    "DEFAULT_ZERO_ONE_SEED",
    "DEFAULT_LOW_FREQUENCY_MAX",
    "C_RANGE",
    "ZeroOneResult",
    "ZeroOneMultiResult",
    "zero_one_test",
    "zero_one_test_multi",
    "spectral_fraction",
    "principal_observables",
]

DEFAULT_ZERO_ONE_SEED = 20090101
C_RANGE = (np.pi / 5, 4 * np.pi / 5)
"""Interval of the random frequencies c (Gottwald & Melbourne 2009)."""
DEFAULT_LOW_FREQUENCY_MAX = 0.7
"""Largest fraction of the variance below the band of c for a usable K (module docstring)."""
MIN_SAMPLES = 20


@dataclass(frozen=True, eq=False)
class ZeroOneResult:
    """Result of :func:`zero_one_test` on one observable.

    Attributes
    ----------
    K : float
        Median of the per-c correlations (≈ 0 regular, ≈ 1 chaotic).
    c_values : ndarray
        The frequencies :math:`c` used (sorted).
    K_c : ndarray
        :math:`K_c` for each ``c_values`` entry.
    n_samples : int
        Length :math:`N` of the observable.
    n_cut : int
        Largest lag :math:`n_{cut}`.
    seed : int
        Seed of the generator for ``c`` and the regularisation noise.
    mean : float
        The mean removed from the observable.
    low_frequency_fraction : float
        Fraction of the variance at frequencies below ``c_range`` (NaN for a
        constant signal).
    status : str
        ``"ok"``; ``"oversampled"`` (``low_frequency_fraction`` above the
        limit: K is not evidence, see the module docstring); ``"constant_signal"``
        (zero variance: K = 0 by definition, the observable is trivially
        regular).
    """

    K: float
    c_values: np.ndarray
    K_c: np.ndarray
    n_samples: int
    n_cut: int
    seed: int
    mean: float = 0.0
    low_frequency_fraction: float = float("nan")
    status: str = "ok"

    @property
    def usable(self) -> bool:
        """True when K is evidence about the dynamics (status ``"ok"``)."""
        return self.status == "ok"

    def to_dict(self, per_c: bool = True) -> dict:
        """JSON-serialisable representation (``per_c=False``: without the c and K_c arrays)."""
        out = {
            "K": float(self.K),
            "n_samples": int(self.n_samples),
            "n_cut": int(self.n_cut),
            "seed": int(self.seed),
            "mean": float(self.mean),
            "low_frequency_fraction": (None if not np.isfinite(self.low_frequency_fraction)
                                       else float(self.low_frequency_fraction)),
            "status": self.status,
        }
        if per_c:
            out["c_values"] = np.asarray(self.c_values).tolist()
            out["K_c"] = np.asarray(self.K_c).tolist()
        return out


@dataclass(frozen=True, eq=False)
class ZeroOneMultiResult:
    """Result of :func:`zero_one_test_multi`: K per observable and combined.

    Attributes
    ----------
    K : float
        Combined K: the maximum of K over the usable observables (over all
        non-constant ones when none is usable; 0 when all are constant).
    names : tuple of str
        Name of each observable (column).
    observables : tuple of ZeroOneResult
        The test on each observable, in column order.
    used : tuple of int
        Indices of the observables the combination was taken over.
    status : str
        ``"ok"`` if at least one observable is usable; otherwise
        ``"oversampled"`` (some observable varies but none has enough power in
        the band of c) or ``"constant_signal"`` (every column is constant).
    rule : str
        The combination rule, ``"max"`` (module docstring).
    """

    K: float
    names: tuple
    observables: tuple
    used: tuple
    status: str
    rule: str = "max"

    @property
    def K_per_observable(self) -> np.ndarray:
        """K of each observable, in column order."""
        return np.array([r.K for r in self.observables])

    @property
    def deciding(self) -> str | None:
        """Name of the observable that gave the combined K (None if none was used)."""
        if not self.used:
            return None
        best = max(self.used, key=lambda i: self.observables[i].K)
        return self.names[best]

    @property
    def usable(self) -> bool:
        """True when the combined K is evidence about the dynamics (status ``"ok"``)."""
        return self.status == "ok"

    def to_dict(self) -> dict:
        """JSON-serialisable summary (per observable: K, low-frequency fraction, status; no per-c arrays)."""
        return {
            "K": float(self.K),
            "rule": self.rule,
            "status": self.status,
            "deciding": self.deciding,
            "observables": [dict(name=name, **r.to_dict(per_c=False))
                            for name, r in zip(self.names, self.observables)],
        }


# --------------------------------------------------------------------------- helpers
def _mean_square_displacement(z: np.ndarray, n_cut: int) -> np.ndarray:
    """:math:`M(n) = \\frac{1}{N-n}\\sum_j |z_{j+n}-z_j|^2` for ``n = 1..n_cut``.

    Uses :math:`|a-b|^2 = |a|^2 + |b|^2 - 2\\,\\mathrm{Re}(a\\bar b)`, with the
    cross term from a zero-padded FFT autocorrelation and the square terms from
    cumulative sums.
    """
    n = z.size
    size = 1 << int(np.ceil(np.log2(2 * n)))
    spec = np.fft.fft(z, size)
    acf = np.fft.ifft(spec * np.conj(spec))[: n_cut + 1]  # acf[k] = sum_j z_{j+k} conj(z_j)
    sq = np.abs(z) ** 2
    csum = np.concatenate(([0.0], np.cumsum(sq)))
    lags = np.arange(1, n_cut + 1)
    head = csum[n - lags]  # sum_{j < N-n} |z_j|^2
    tail = csum[n] - csum[lags]  # sum_{j >= n} |z_j|^2
    msd = (head + tail - 2.0 * acf[1:].real) / (n - lags)
    return np.maximum(msd, 0.0)


def _correlation(x: np.ndarray, y: np.ndarray) -> float:
    xc = x - x.mean()
    yc = y - y.mean()
    den = np.sqrt(np.dot(xc, xc) * np.dot(yc, yc))
    if not np.isfinite(den) or den <= 0.0:
        return 0.0
    return float(np.dot(xc, yc) / den)


def spectral_fraction(observable, band) -> float:
    """Fraction of the variance of the centred observable at frequencies in ``band``.

    From the one-sided periodogram :math:`P_k = |\\hat\\phi_k|^2` of the
    centred series at :math:`\\omega_k = 2\\pi k/N` [rad/sample], with the
    Parseval weights :math:`w_k = 2` for :math:`0 < k < N/2` and 1 at the
    Nyquist bin,

    .. math:: f = \\frac{\\sum_{\\omega_k \\in (\\omega_1, \\omega_2)} w_k P_k}
                         {\\sum_{k \\ge 1} w_k P_k}.

    Parameters
    ----------
    observable : array_like, shape (N,)
    band : (float, float)
        Open interval :math:`(\\omega_1, \\omega_2)` in rad/sample, within [0, pi].

    Returns
    -------
    float
        In [0, 1]; NaN for a constant signal.  ``spectral_fraction(x, (0,
        pi/5))`` is the oversampling check of the module docstring.
    """
    phi = np.asarray(observable, dtype=float).ravel()
    lo, hi = float(band[0]), float(band[1])
    if not (0.0 <= lo < hi <= np.pi):
        raise CaseError(f"band: must satisfy 0 <= low < high <= pi, got {band}")
    phi = phi - phi.mean()
    n = phi.size
    power = np.abs(np.fft.rfft(phi)) ** 2
    k = np.arange(power.size)
    weight = np.where(2 * k < n, 2.0, 1.0)
    weight[0] = 0.0
    total = float(np.dot(weight, power))
    if not total > 0.0:
        return float("nan")
    omega = 2.0 * np.pi * k / n
    inside = (omega > lo) & ((omega < hi) | (hi >= np.pi))  # a band up to pi holds the Nyquist bin
    return float(np.dot(weight[inside], power[inside]) / total)


def _check_options(n_c, c_range, regularisation, low_frequency_max):
    if int(n_c) < 1:
        raise CaseError(f"n_c: must be a positive integer, got {n_c}")
    lo, hi = float(c_range[0]), float(c_range[1])
    if not (0.0 < lo < hi < np.pi):
        raise CaseError(f"c_range: must satisfy 0 < low < high < pi, got {c_range}")
    if not np.isfinite(regularisation) or regularisation < 0.0:
        raise CaseError(f"regularisation: must be a non-negative finite number, got {regularisation}")
    if not (np.isfinite(low_frequency_max) and 0.0 < low_frequency_max <= 1.0):
        raise CaseError(f"low_frequency_max: must be in (0, 1], got {low_frequency_max}")
    return lo, hi


def _n_cut(n: int, n_cut) -> int:
    cut = n // 10 if n_cut is None else int(n_cut)
    if not 2 <= cut <= n - 2:
        raise CaseError(f"n_cut: must be in [2, N-2] = [2, {n - 2}], got {cut}")
    return cut


def _draws(seed, n_c, lo, hi, cut):
    rng = np.random.default_rng(int(seed))
    c_values = np.sort(rng.uniform(lo, hi, int(n_c)))
    eta = rng.uniform(-0.5, 0.5, (int(n_c), cut))
    return c_values, eta


def _single(phi, c_values, eta, cut, seed, regularisation, low_frequency_max, c_range, strict, name):
    """The test on one validated, finite observable with given draws."""
    n = phi.size
    mean = float(phi.mean())
    centred = phi - mean
    var = float(np.mean(centred * centred))
    scale = max(float(np.max(np.abs(phi))), 1e-300)
    if var <= (1e-14 * scale) ** 2:
        return ZeroOneResult(K=0.0, c_values=c_values, K_c=np.zeros(c_values.size), n_samples=n,
                             n_cut=cut, seed=int(seed), mean=mean, status="constant_signal")
    f_low = spectral_fraction(centred, (0.0, c_range[0]))
    oversampled = f_low > low_frequency_max
    if strict and oversampled:
        raise CaseError(f"{name}: looks oversampled, {f_low:.3g} of its variance is below the test "
                        f"frequencies c > {c_range[0]:.3g} rad/sample (at most {low_frequency_max} "
                        f"allowed); use one sample per forcing period")
    j = np.arange(1, n + 1, dtype=float)
    lags = np.arange(1, cut + 1, dtype=float)
    kc = np.empty(c_values.size)
    for i, c in enumerate(c_values):
        # z(n) = p_c(n) + i q_c(n) = sum_{j<=n} phi~(j) e^{i j c}
        z = np.cumsum(centred * np.exp(1j * c * j))
        d = _mean_square_displacement(z, cut) + regularisation * var * eta[i]
        kc[i] = _correlation(lags, d)
    return ZeroOneResult(K=float(np.median(kc)), c_values=c_values, K_c=kc, n_samples=n, n_cut=cut,
                         seed=int(seed), mean=mean, low_frequency_fraction=f_low,
                         status="oversampled" if oversampled else "ok")


def _run(x, field, labels, n_c, seed, n_cut, c_range, regularisation, low_frequency_max, strict):
    """Validate an (N, m) array and run the test on each column with the same draws."""
    if x.shape[0] < MIN_SAMPLES:
        raise CaseError(f"{field}: needs at least {MIN_SAMPLES} samples, got {x.shape[0]}")
    if not np.all(np.isfinite(x)):
        raise CaseError(f"{field}: contains non-finite values")
    lo, hi = _check_options(n_c, c_range, regularisation, low_frequency_max)
    cut = _n_cut(x.shape[0], n_cut)
    c_values, eta = _draws(seed, n_c, lo, hi, cut)
    return tuple(_single(x[:, i], c_values, eta, cut, seed, regularisation, low_frequency_max,
                         (lo, hi), strict, labels[i]) for i in range(x.shape[1]))


# --------------------------------------------------------------------------- public API
def zero_one_test(observable, n_c: int = 100, seed: int = DEFAULT_ZERO_ONE_SEED,
                  n_cut: int | None = None, c_range=C_RANGE, regularisation: float = 1e-6,
                  low_frequency_max: float = DEFAULT_LOW_FREQUENCY_MAX, strict: bool = False) -> ZeroOneResult:
    """0-1 test for chaos on one observable (correlation method, median over random c).

    Parameters
    ----------
    observable : array_like, shape (N,)
        Scalar observable, one sample per forcing period (stroboscopic; not
        oversampled, see the module docstring); drop the transient first.
        N >= 20 is required, a few hundred or more is advisable.
    n_c : int, optional
        Number of random frequencies :math:`c`; default 100.
    seed : int, optional
        Seed for :func:`numpy.random.default_rng`; the same input and seed give
        the same K bit for bit.
    n_cut : int, optional
        Largest lag; default ``N // 10``.
    c_range : (float, float), optional
        Interval for :math:`c`; default :math:`(\\pi/5, 4\\pi/5)`.
    regularisation : float, optional
        :math:`\\alpha` of the regularisation term (module docstring); 0
        disables it.
    low_frequency_max : float, optional
        Largest fraction of the variance below ``c_range`` for status ``"ok"``
        (default :data:`DEFAULT_LOW_FREQUENCY_MAX`); 1 disables the check.
    strict : bool, optional
        Raise :class:`~gearbif.model.case.CaseError` instead of returning
        status ``"oversampled"``.

    Returns
    -------
    ZeroOneResult
        ``K`` = median over ``c`` of :math:`K_c = \\operatorname{corr}(n,
        \\tilde D_c(n))`, in [-1, 1]; regular data may give slightly negative
        K.  Check ``status`` (or ``usable``) before reading K as evidence.
    """
    phi = np.asarray(observable, dtype=float).ravel()
    return _run(phi[:, None], "observable", ("observable",), n_c, seed, n_cut, c_range, regularisation,
                low_frequency_max, strict)[0]


def zero_one_test_multi(samples, names=None, *, n_c: int = 100, seed: int = DEFAULT_ZERO_ONE_SEED,
                        n_cut: int | None = None, c_range=C_RANGE, regularisation: float = 1e-6,
                        low_frequency_max: float = DEFAULT_LOW_FREQUENCY_MAX,
                        strict: bool = False) -> ZeroOneMultiResult:
    """0-1 test on each column of a (samples × observables) array, combined by the maximum.

    Parameters
    ----------
    samples : array_like, shape (N, m)
        m observables, one row per forcing period (a 1-D array is one
        observable).  Each column is tested on its own (centred, with the same
        c values and noise draws); scaling a column does not change its K.
    names : sequence of str, optional
        One name per column (default ``"observable 0"``, ...).
    n_c, seed, n_cut, c_range, regularisation, low_frequency_max, strict
        As in :func:`zero_one_test`; with ``strict=True`` any oversampled
        column is refused.

    Returns
    -------
    ZeroOneMultiResult
        Per-observable results and the combined K (the maximum over the
        usable observables; rule and reasoning in the module docstring).
    """
    x = np.asarray(samples, dtype=float)
    if x.ndim == 1:
        x = x[:, None]
    if x.ndim != 2 or x.shape[1] < 1:
        raise CaseError(f"samples: must be an (N, m >= 1) array, got shape {np.shape(samples)}")
    m = x.shape[1]
    if names is None:
        names = tuple(f"observable {i}" for i in range(m))
    else:
        names = tuple(str(s) for s in names)
        if len(names) != m:
            raise CaseError(f"names: expected {m} names (one per column), got {len(names)}")
    labels = tuple(f"samples[:, {i}] ({name})" for i, name in enumerate(names))
    results = _run(x, "samples", labels, n_c, seed, n_cut, c_range, regularisation, low_frequency_max,
                   strict)
    used = tuple(i for i, r in enumerate(results) if r.status == "ok")
    status = "ok"
    if not used:
        used = tuple(i for i, r in enumerate(results) if r.status != "constant_signal")
        status = "oversampled" if used else "constant_signal"
    k = max((results[i].K for i in used), default=0.0)
    return ZeroOneMultiResult(K=float(k), names=names, observables=results, used=used, status=status)


def principal_observables(samples, relative_floor: float = 1e-3, max_components: int = 6) -> np.ndarray:
    """Leading principal components of a state record, each scaled to unit variance.

    The samples are centred and decomposed, :math:`X - \\bar X = U S V^T`; the
    components :math:`X V_k / \\sigma_k` with :math:`\\sigma_k \\ge`
    ``relative_floor`` :math:`\\cdot\\,\\sigma_1` are kept (at most
    ``max_components``, largest first), where :math:`\\sigma_k` is the
    standard deviation of component :math:`k`.  The floor keeps out
    components at the noise level of the record (integration error, a few
    orders of magnitude below the attractor's size), which the 0-1 test would
    read as diffusion; the columns of ``samples`` must be in comparable units
    (e.g. displacements and velocities divided by the forcing angular
    frequency), since principal components mix them.

    Parameters
    ----------
    samples : array_like, shape (N, d)
    relative_floor : float
        Least standard deviation of a kept component relative to the first.
    max_components : int
        Most components returned.

    Returns
    -------
    ndarray, shape (N, m)
        ``m >= 1`` unit-variance components (the one centred column of zeros
        if the record is constant).
    """
    x = np.asarray(samples, dtype=float)
    if x.ndim == 1:
        x = x[:, None]
    if x.ndim != 2 or x.shape[0] < 2:
        raise CaseError(f"samples: must be an (N >= 2, d) array, got shape {np.shape(samples)}")
    if not (np.isfinite(relative_floor) and 0.0 < relative_floor <= 1.0):
        raise CaseError(f"relative_floor: must be in (0, 1], got {relative_floor}")
    if int(max_components) < 1:
        raise CaseError(f"max_components: must be a positive integer, got {max_components}")
    centred = x - x.mean(axis=0)
    _, s, vt = np.linalg.svd(centred, full_matrices=False)
    if s.size == 0 or not s[0] > 0.0:
        return centred[:, :1] * 0.0
    keep = [k for k in range(s.size) if s[k] >= relative_floor * s[0]][: int(max_components)]
    std = s[keep] / np.sqrt(x.shape[0])
    return (centred @ vt[keep].T) / std
