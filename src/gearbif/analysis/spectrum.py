"""Amplitude spectra, exact order amplitudes and spectral peak bookkeeping.

Everything here is generic signal processing on uniformly sampled real
signals; nothing knows about gears.  Frequencies are in Hz when a
``sample_rate`` in Hz is given (SI at the interface), or in "orders" (multiples
of a base frequency such as the mesh frequency) for :func:`order_amplitudes`.

Amplitude scaling
-----------------
For samples :math:`x_n`, :math:`n = 0..N-1`, and a window :math:`w_n` the
windowed DFT is

.. math:: X_k = \\sum_{n=0}^{N-1} w_n x_n e^{-2\\pi i k n / N}.

A sinusoid :math:`A\\cos(2\\pi f_k n/\\Delta + \\varphi)` exactly on bin ``k``
(:math:`0 < k < N/2`) gives :math:`|X_k| = A\\,S_1/2` with the coherent sum
:math:`S_1 = \\sum_n w_n`, so the one-sided amplitude spectrum is

.. math:: a_k = \\frac{2|X_k|}{S_1}\\; (0 < k < N/2), \\qquad
          a_0 = \\frac{|X_0|}{S_1}, \\qquad a_{N/2} = \\frac{|X_{N/2}|}{S_1}.

Dividing by :math:`S_1` instead of :math:`N` is the *window (coherent gain)
correction*: the coherent gain is :math:`G = S_1/N` (1 for the rectangular
window, 1/2 for the Hann window), and without it a Hann-windowed sine would
show half its amplitude.  Off-bin tones are attenuated by the window's
scalloping loss (Hann: at most -1.42 dB, i.e. a factor 0.849 half a bin away);
use the ``"flattop"`` window when amplitudes of off-bin tones matter, or
:func:`order_amplitudes` when the record holds an integer number of periods of
the base frequency (then the rectangular window is exact).  The equivalent
noise bandwidth :math:`N S_2 / S_1^2` (bins, :math:`S_2 = \\sum w_n^2`) is
reported for noise-floor interpretation.

Incommensurate peaks
--------------------
A periodic response of period :math:`k` forcing periods has all its spectral
lines at rational multiples :math:`p/q\\,f_0` with :math:`q \\mid k`.  A line at
a frequency ratio :math:`f/f_0` that is farther than ``tol`` from every
:math:`p/q` with :math:`q \\le q_{max}` is evidence for a second, independent
frequency (a quasiperiodic torus) or for broadband (chaotic) content.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from fractions import Fraction
from math import gcd

import numpy as np

from gearbif.model.case import CaseError

__all__ = [
    "AmplitudeSpectrum",
    "OrderAmplitudes",
    "SpectralPeak",
    "PeakRationality",
    "IncommensurabilityReport",
    "amplitude_spectrum",
    "order_amplitudes",
    "spectral_peaks",
    "peak_ratio_incommensurate",
]


def _jsonable(value):
    """Plain-Python, JSON-safe copy of a result field (non-finite floats -> None)."""
    if hasattr(value, "to_dict"):
        return value.to_dict()
    if isinstance(value, (np.ndarray, list, tuple)):
        return [_jsonable(v) for v in (value.tolist() if isinstance(value, np.ndarray) else value)]
    if isinstance(value, (float, np.floating)):
        return float(value) if np.isfinite(value) else None
    return value.item() if isinstance(value, np.generic) else value


def _fields_dict(obj) -> dict:
    return {f.name: _jsonable(getattr(obj, f.name)) for f in fields(obj)}


_WINDOW_ALIASES = {"rect": "boxcar", "rectangular": "boxcar", "none": "boxcar", "hanning": "hann"}

#: Cosine-sum coefficients a_k of the windows computed here (w_j = sum_k (-1)^k a_k cos(2 pi k j / N)).
_COSINE_WINDOWS = {"boxcar": (1.0,), "hann": (0.5, 0.5), "hamming": (0.54, 0.46),
                   "blackman": (0.42, 0.5, 0.08)}


def window_values(name: str, n: int) -> np.ndarray:
    """The periodic (DFT-even) window ``name`` of length ``n``, as ``scipy.signal.get_window``.

    The cosine sums of :data:`_COSINE_WINDOWS` (boxcar, Hann, Hamming, Blackman)
    are computed here, :math:`w_j = \\sum_k (-1)^k a_k \\cos(2\\pi k j/N)`,
    j = 0..N-1 (scipy's values to rounding); every other name goes to scipy,
    imported only then (``scipy.signal`` costs about a second at every start of
    a process that computes a spectrum). Raises ValueError for an unknown name.
    """
    coeffs = _COSINE_WINDOWS.get(name)
    if coeffs is not None and n <= 1:
        if n < 1:
            raise ValueError(f"window length must be a positive integer, got {n}")
        return np.ones(1)                       # scipy's convention for length 1
    if coeffs is None:
        from scipy.signal import get_window
        return np.asarray(get_window(name, n, fftbins=True), dtype=float)
    phase = 2.0 * np.pi * np.arange(n) / n
    w = np.full(n, coeffs[0])
    for k, a in enumerate(coeffs[1:], start=1):
        w += (-1.0) ** k * a * np.cos(k * phase)
    return w


def _as_signal(signal, name: str = "signal") -> np.ndarray:
    x = np.asarray(signal, dtype=float)
    if x.ndim != 1:
        raise CaseError(f"{name}: must be a one-dimensional array, got shape {x.shape}")
    if x.size < 2:
        raise CaseError(f"{name}: needs at least 2 samples, got {x.size}")
    if not np.all(np.isfinite(x)):
        raise CaseError(f"{name}: contains non-finite values")
    return x


@dataclass(frozen=True, eq=False)
class AmplitudeSpectrum:
    """One-sided amplitude spectrum (see module docstring for the scaling).

    Attributes
    ----------
    frequencies : ndarray
        Bin frequencies :math:`f_k = k f_s / N` [Hz], ``k = 0..N//2``.
    amplitudes : ndarray
        Amplitudes :math:`a_k` in the units of the signal (peak, not RMS).
    sample_rate : float
        Sampling rate :math:`f_s` [Hz].
    n_samples : int
        Record length :math:`N`.
    window : str
        Window name as passed to :func:`scipy.signal.get_window`.
    coherent_gain : float
        :math:`S_1/N`, divided out of the amplitudes.
    enbw_bins : float
        Equivalent noise bandwidth :math:`N S_2/S_1^2` in bins.
    detrend : str
        ``"none"``, ``"constant"`` or ``"linear"``.
    status : str
        ``"ok"``.
    """

    frequencies: np.ndarray
    amplitudes: np.ndarray
    sample_rate: float
    n_samples: int
    window: str
    coherent_gain: float
    enbw_bins: float
    detrend: str
    status: str = "ok"

    @property
    def resolution(self) -> float:
        """Bin spacing :math:`f_s/N` [Hz]."""
        return self.sample_rate / self.n_samples

    def to_dict(self) -> dict:
        """JSON-serialisable representation."""
        return _fields_dict(self)


def _detrend_mode(detrend) -> str:
    if detrend is True:
        return "constant"
    if detrend is False or detrend is None:
        return "none"
    if detrend in ("constant", "linear", "none"):
        return detrend
    raise CaseError(f"detrend: must be True, False, 'constant', 'linear' or 'none', got {detrend!r}")


def amplitude_spectrum(signal, sample_rate: float, window: str = "hann", detrend=True) -> AmplitudeSpectrum:
    """One-sided amplitude spectrum with window (coherent gain) correction.

    Parameters
    ----------
    signal : array_like, shape (N,)
        Uniformly sampled real signal.
    sample_rate : float
        Sampling rate :math:`f_s` [Hz].
    window : str, optional
        Any window name accepted by :func:`scipy.signal.get_window`
        (periodic/DFT-even form), plus ``"rectangular"``; default ``"hann"``.
    detrend : bool or {"constant", "linear", "none"}, optional
        ``True`` (default) removes the mean before windowing, so the DC bin
        holds only what the window leaks; ``"linear"`` removes a least-squares
        line.

    Returns
    -------
    AmplitudeSpectrum
        Amplitudes :math:`a_k = 2|X_k|/S_1` (:math:`a_0, a_{N/2}` without
        the factor 2), so that a sine of amplitude ``A`` exactly on a bin
        shows a peak of height ``A`` for every window.
    """
    x = _as_signal(signal)
    fs = float(sample_rate)
    if not np.isfinite(fs) or fs <= 0.0:
        raise CaseError(f"sample_rate: must be a positive finite number, got {sample_rate}")
    mode = _detrend_mode(detrend)
    n = x.size
    if mode == "constant":
        x = x - x.mean()
    elif mode == "linear":
        t = np.arange(n, dtype=float)
        slope, intercept = np.polyfit(t, x, 1)
        x = x - (slope * t + intercept)
    name = _WINDOW_ALIASES.get(str(window).lower(), str(window))
    try:
        w = window_values(name, n)
    except (ValueError, TypeError) as exc:
        raise CaseError(f"window: unknown window {window!r} ({exc})") from None
    s1, s2 = float(w.sum()), float(np.sum(w * w))
    amps = 2.0 * np.abs(np.fft.rfft(w * x)) / s1
    amps[0] *= 0.5
    if n % 2 == 0:
        amps[-1] *= 0.5  # the Nyquist bin has no negative-frequency twin
    freqs = np.fft.rfftfreq(n, d=1.0 / fs)
    return AmplitudeSpectrum(freqs, amps, fs, n, str(window), s1 / n, n * s2 / (s1 * s1), mode)


@dataclass(frozen=True, eq=False)
class OrderAmplitudes:
    """Amplitudes and phases at exact orders of the base frequency.

    The signal is modelled on the analysed record as
    :math:`x_n \\approx \\sum_o A_o \\cos(2\\pi o\\, n/P + \\varphi_o)`.

    Attributes
    ----------
    orders : tuple of float
        Orders :math:`o = p/q` (multiples of the base frequency).
    amplitudes : ndarray
        :math:`A_o` (for order 0: the mean).
    phases : ndarray
        :math:`\\varphi_o` [rad], relative to the first analysed sample.
    samples_per_period : int
        :math:`P`, samples per base period.
    n_periods : int
        Number :math:`M` of whole base periods analysed (the last ``M P``
        samples of the record); a multiple of every order's denominator.
    status : str
        ``"ok"``.
    """

    orders: tuple
    amplitudes: np.ndarray
    phases: np.ndarray
    samples_per_period: int
    n_periods: int
    status: str = "ok"

    def amplitude(self, order) -> float:
        """Amplitude at one of the analysed orders."""
        target = float(order)
        for o, a in zip(self.orders, self.amplitudes):
            if abs(o - target) <= 1e-12 * max(1.0, abs(target)):
                return float(a)
        raise KeyError(f"order {order} was not analysed")

    def to_dict(self) -> dict:
        """JSON-serialisable representation."""
        return _fields_dict(self)


def _as_fraction(order, max_denominator: int = 64) -> Fraction:
    if isinstance(order, Fraction):
        return order
    value = float(order)
    if not np.isfinite(value) or value < 0.0:
        raise CaseError(f"orders: must be non-negative finite numbers, got {order}")
    frac = Fraction(value).limit_denominator(max_denominator)
    if abs(float(frac) - value) > 1e-9 * max(1.0, value):
        raise CaseError(f"orders: {order} is not a ratio p/q with q <= {max_denominator}; "
                        "exact order amplitudes need rational orders")
    return frac


def order_amplitudes(signal, samples_per_period: int, orders) -> OrderAmplitudes:
    """Exact amplitudes at rational orders of the base frequency.

    With :math:`P` samples per base period the record's last :math:`M` whole
    periods are used, :math:`M` the largest number of recorded periods that is
    a multiple of the least common denominator :math:`L` of the orders, so
    that every order :math:`o = p/q` falls on the exact DFT bin
    :math:`m = oM` of the :math:`N = MP` analysed samples.  Then (rectangular
    window, no leakage)

    .. math:: A_o e^{i\\varphi_o} = \\frac{2}{N}\\sum_{n=0}^{N-1} x_n
              e^{-2\\pi i m n/N}

    (factor 1 instead of 2 for :math:`m = 0` and :math:`m = N/2`), which is
    exact for any signal that is periodic with the base period times
    :math:`L` — errors are at round-off level.  Orders above the Nyquist
    order :math:`P/2` are rejected.

    Parameters
    ----------
    signal : array_like, shape (n,)
        Uniformly sampled signal (drop the transient before calling).
    samples_per_period : int
        :math:`P`, samples per base (e.g. mesh) period; must be an integer.
    orders : sequence of float or Fraction
        Orders :math:`o \\ge 0`; floats are converted to ratios with
        denominators up to 64 (e.g. 0.5, 1/3, 2).

    Returns
    -------
    OrderAmplitudes
    """
    x = _as_signal(signal)
    p_float = float(samples_per_period)
    if not np.isfinite(p_float) or p_float < 2 or p_float != round(p_float):
        raise CaseError(f"samples_per_period: must be an integer >= 2, got {samples_per_period}")
    period = int(round(p_float))
    order_list = list(np.atleast_1d(np.asarray(orders, dtype=object)))
    if not order_list:
        raise CaseError("orders: must contain at least one order")
    fracs = [_as_fraction(o) for o in order_list]
    lcd = 1
    for f in fracs:
        lcd = lcd * f.denominator // gcd(lcd, f.denominator)
    recorded = x.size // period
    n_periods = (recorded // lcd) * lcd
    if n_periods == 0:
        raise CaseError(f"signal: holds {recorded} whole periods of {period} samples, needs at least "
                        f"{lcd} for the requested orders")
    seg = x[x.size - n_periods * period:]
    n = seg.size
    amps = np.empty(len(fracs))
    phases = np.empty(len(fracs))
    for i, f in enumerate(fracs):
        m = f.numerator * (n_periods // f.denominator)
        if 2 * m > n:
            raise CaseError(f"orders: {float(f)} is above the Nyquist order {period / 2}")
        # Reduce m*n modulo N in integers so the phase argument stays exact.
        arg = 2.0 * np.pi * ((m * np.arange(n)) % n) / n
        coef = np.sum(seg * np.exp(-1j * arg))
        scale = 1.0 / n if (m == 0 or 2 * m == n) else 2.0 / n
        amps[i] = abs(coef) * scale
        phases[i] = float(np.angle(coef))
    return OrderAmplitudes(tuple(float(f) for f in fracs), amps, phases, period, n_periods)


@dataclass(frozen=True)
class SpectralPeak:
    """One spectral line.

    Attributes
    ----------
    frequency : float
        Peak frequency, refined by a parabola through the log-amplitudes of
        the three bins around the maximum (exact for a Gaussian peak shape;
        for the Hann window the bias is below 0.02 bin).
    amplitude : float
        Amplitude at the maximum bin (not corrected for scalloping).
    index : int
        Bin index of the local maximum.
    """

    frequency: float
    amplitude: float
    index: int

    def to_dict(self) -> dict:
        """JSON-serialisable representation."""
        return _fields_dict(self)


def spectral_peaks(freqs, amps, rel_threshold: float = 0.01, max_peaks: int = 20,
                   include_dc: bool = False) -> tuple:
    """Local maxima of an amplitude spectrum above a relative threshold.

    A bin ``i`` is a peak if :math:`a_i > a_{i-1}`, :math:`a_i \\ge a_{i+1}`
    and :math:`a_i \\ge r\\,\\max_j a_j` (the maximum taken over the bins
    considered).  Peaks are returned by decreasing amplitude, at most
    ``max_peaks`` of them; ties are broken by the lower frequency so the
    result is deterministic.

    Parameters
    ----------
    freqs, amps : array_like, shape (K,)
        Bin frequencies (increasing, uniform spacing) and amplitudes, e.g.
        from :func:`amplitude_spectrum`.
    rel_threshold : float, optional
        :math:`r \\in [0, 1]`; default 0.01 (-40 dB).
    max_peaks : int, optional
        Maximum number of peaks returned; default 20.
    include_dc : bool, optional
        Whether bin 0 may be a peak (default False: the DC bin is ignored,
        also for the threshold).

    Returns
    -------
    tuple of SpectralPeak
    """
    f = np.asarray(freqs, dtype=float)
    a = np.asarray(amps, dtype=float)
    if f.ndim != 1 or a.shape != f.shape:
        raise CaseError(f"amps: must have the shape of freqs {f.shape}, got {a.shape}")
    if not 0.0 <= rel_threshold <= 1.0:
        raise CaseError(f"rel_threshold: must be in [0, 1], got {rel_threshold}")
    if int(max_peaks) < 1:
        raise CaseError(f"max_peaks: must be a positive integer, got {max_peaks}")
    if f.size < 3:
        return ()
    first = 0 if include_dc else 1
    region = a[first:]
    top = float(region.max()) if region.size else 0.0
    if top <= 0.0:
        return ()
    left = np.concatenate(([-np.inf], a[:-1]))
    right = np.concatenate((a[1:], [-np.inf]))
    cand = np.nonzero((a > left) & (a >= right) & (a >= rel_threshold * top))[0]
    cand = cand[cand >= first]
    order = np.lexsort((cand, -a[cand]))
    df = f[1] - f[0]
    peaks = []
    for i in cand[order][: int(max_peaks)]:
        freq = float(f[i])
        if 0 < i < f.size - 1 and a[i - 1] > 0 and a[i + 1] > 0:
            lm, l0, lp = np.log(a[i - 1]), np.log(a[i]), np.log(a[i + 1])
            denom = lm - 2.0 * l0 + lp
            if denom < 0.0:
                delta = 0.5 * (lm - lp) / denom
                freq = float(f[i] + np.clip(delta, -0.5, 0.5) * df)
        peaks.append(SpectralPeak(frequency=freq, amplitude=float(a[i]), index=int(i)))
    return tuple(peaks)


@dataclass(frozen=True)
class PeakRationality:
    """Nearest low-order rational for one peak's frequency ratio.

    Attributes
    ----------
    frequency : float
        Peak frequency [Hz].
    ratio : float
        :math:`f/f_0`.
    numerator, denominator : int
        Best :math:`p/q` with :math:`q \\le q_{max}`.
    distance : float
        :math:`|f/f_0 - p/q|`.
    commensurate : bool
        ``distance <= tol``.
    """

    frequency: float
    ratio: float
    numerator: int
    denominator: int
    distance: float
    commensurate: bool

    def to_dict(self) -> dict:
        """JSON-serialisable representation."""
        return _fields_dict(self)


@dataclass(frozen=True)
class IncommensurabilityReport:
    """Which spectral peaks are not at low-order rational multiples of f0.

    Attributes
    ----------
    base_frequency : float
        :math:`f_0` [Hz].
    tol : float
        Tolerance on the ratio :math:`f/f_0`.
    qmax : int
        Largest denominator considered.
    peaks : tuple of PeakRationality
        One entry per peak, in input order.
    """

    base_frequency: float
    tol: float
    qmax: int
    peaks: tuple

    @property
    def incommensurate_frequencies(self) -> tuple:
        """Frequencies of the peaks farther than ``tol`` from every p/q."""
        return tuple(p.frequency for p in self.peaks if not p.commensurate)

    @property
    def n_incommensurate(self) -> int:
        """Number of incommensurate peaks."""
        return sum(1 for p in self.peaks if not p.commensurate)

    @property
    def any_incommensurate(self) -> bool:
        """True if at least one peak is incommensurate."""
        return self.n_incommensurate > 0

    def to_dict(self) -> dict:
        """JSON-serialisable representation."""
        out = _fields_dict(self)
        out["incommensurate_frequencies"] = _jsonable(self.incommensurate_frequencies)
        out["n_incommensurate"] = self.n_incommensurate
        return out


def peak_ratio_incommensurate(peaks, base_freq: float, tol: float = 1e-3, qmax: int = 8) -> IncommensurabilityReport:
    """Classify peaks as at / not at rational multiples of a base frequency.

    For each peak frequency :math:`f` the ratio :math:`\\rho = f/f_0` is
    compared with every :math:`p/q`, :math:`1 \\le q \\le q_{max}`,
    :math:`p = \\mathrm{round}(\\rho q)`; the peak is *commensurate* if
    :math:`\\min_{q} |\\rho - p/q| \\le` ``tol``.  Incommensurate peaks are
    evidence for a second fundamental frequency (quasiperiodicity) or for
    broadband chaos.

    ``tol`` must exceed the uncertainty of the peak frequencies (a few
    hundredths of a bin, divided by :math:`f_0`, for interpolated Hann peaks) but be small
    compared with the spacing :math:`\\sim 1/q_{max}^2` of the rationals, or
    every ratio is "close to" some :math:`p/q`.

    Parameters
    ----------
    peaks : sequence of SpectralPeak or float
        Peaks (or bare frequencies [Hz]).
    base_freq : float
        :math:`f_0` [Hz], e.g. the mesh (forcing) frequency.
    tol : float, optional
        Tolerance on :math:`\\rho`; default 1e-3.
    qmax : int, optional
        Largest denominator; default 8.

    Returns
    -------
    IncommensurabilityReport
    """
    f0 = float(base_freq)
    if not np.isfinite(f0) or f0 <= 0.0:
        raise CaseError(f"base_freq: must be a positive finite number, got {base_freq}")
    if not np.isfinite(tol) or tol < 0.0:
        raise CaseError(f"tol: must be a non-negative finite number, got {tol}")
    if int(qmax) < 1:
        raise CaseError(f"qmax: must be a positive integer, got {qmax}")
    qmax = int(qmax)
    out = []
    for peak in peaks:
        freq = float(peak.frequency) if isinstance(peak, SpectralPeak) else float(peak)
        rho = freq / f0
        best = (np.inf, 0, 1)
        for q in range(1, qmax + 1):
            p = int(round(rho * q))
            d = abs(rho - p / q)
            if d < best[0] - 1e-15:
                best = (d, p, q)
        d, p, q = best
        g = gcd(p, q) if p else q
        out.append(PeakRationality(freq, rho, p // g, q // g, float(d), bool(d <= tol)))
    return IncommensurabilityReport(base_frequency=f0, tol=float(tol), qmax=qmax, peaks=tuple(out))
