"""Spectra: amplitude scaling, exact order amplitudes, peaks, incommensurability."""

import numpy as np
import pytest

from gearbif.analysis import (
    amplitude_spectrum,
    order_amplitudes,
    peak_ratio_incommensurate,
    spectral_peaks,
)
from gearbif.model.case import CaseError

FS = 512.0
N = 4096  # bin spacing FS/N = 0.125 Hz
TONES = [(10.0, 1.5, 0.3), (31.25, 0.25, -1.1), (60.0, 0.04, 2.0)]  # (Hz on a bin, amplitude, phase)


def _tone_sum(n=N, fs=FS, tones=TONES, offset=0.0):
    t = np.arange(n) / fs
    return offset + sum(a * np.cos(2 * np.pi * f * t + p) for f, a, p in tones)


@pytest.mark.parametrize("window", ["hann", "rectangular", "flattop", "blackmanharris"])
def test_on_bin_sines_give_their_amplitudes(window):
    spec = amplitude_spectrum(_tone_sum(offset=3.0), FS, window=window)
    df = FS / N
    for f, a, _ in TONES:
        k = int(round(f / df))
        assert spec.frequencies[k] == pytest.approx(f, abs=1e-12)
        assert abs(spec.amplitudes[k] - a) < 1e-10
    # mean removed by the default detrend: the DC bin holds only leakage from the tones (none on bins)
    assert spec.amplitudes[0] < 1e-10
    assert spec.to_dict()["n_samples"] == N


def test_window_correction_and_enbw_of_hann():
    spec = amplitude_spectrum(_tone_sum(), FS, window="hann")
    assert spec.coherent_gain == pytest.approx(0.5, abs=1e-12)
    assert spec.enbw_bins == pytest.approx(1.5, abs=1e-12)


def test_dc_and_nyquist_scaling_rectangular():
    n = 64
    x = 2.0 + 0.7 * np.cos(np.pi * np.arange(n))  # DC 2 and a Nyquist tone of amplitude 0.7
    spec = amplitude_spectrum(x, 1.0, window="rectangular", detrend=False)
    assert spec.amplitudes[0] == pytest.approx(2.0, abs=1e-12)
    assert spec.amplitudes[-1] == pytest.approx(0.7, abs=1e-12)
    assert np.max(spec.amplitudes[1:-1]) < 1e-12


def test_hann_scalloping_half_bin_matches_window_transform():
    # |W(d)|/W(0) = sinc(d)/(1-d^2) for the Hann window (large N): 0.8488 at half a bin.
    n = 4096
    for offset in (0.25, 0.5):
        f = (300 + offset) / n
        spec = amplitude_spectrum(np.cos(2 * np.pi * f * np.arange(n)), 1.0)
        expected = np.sinc(offset) / (1 - offset**2)
        assert np.max(spec.amplitudes) == pytest.approx(expected, rel=1e-6)


def test_order_amplitudes_exact_with_subharmonic_and_partial_record():
    p = 48  # samples per base period
    n = int(37.6 * p)  # a partial period is dropped, and an odd count for order 1/2
    idx = np.arange(n)
    phase = 2 * np.pi * idx / p
    comps = {0.0: 0.8, 0.5: 0.35, 1.0: 1.2, 2.0: 0.2, 3.0: 0.05}
    phases = {0.5: 0.4, 1.0: -0.7, 2.0: 1.9, 3.0: 0.0}
    x = comps[0.0] + sum(comps[o] * np.cos(o * phase + phases[o]) for o in phases)
    res = order_amplitudes(x, p, [0, 0.5, 1, 1.5, 2, 3])
    assert res.n_periods == 36
    expected = [0.8, 0.35, 1.2, 0.0, 0.2, 0.05]
    assert np.max(np.abs(res.amplitudes - expected)) < 1e-10
    # phases relative to the first analysed sample, which is sample n - 36 p
    start = n - res.n_periods * p
    for o in (1.0, 2.0, 3.0, 0.5):
        want = np.angle(np.exp(1j * (o * 2 * np.pi * start / p + phases[o])))
        got = res.phases[res.orders.index(o)]
        assert abs(np.angle(np.exp(1j * (got - want)))) < 1e-9
    assert res.amplitude(1.0) == pytest.approx(1.2, abs=1e-10)
    assert res.to_dict()["orders"] == [0.0, 0.5, 1.0, 1.5, 2.0, 3.0]


def test_order_amplitudes_rejects_bad_input():
    x = np.ones(100)
    with pytest.raises(CaseError, match="samples_per_period"):
        order_amplitudes(x, 10.5, [1])
    with pytest.raises(CaseError, match="Nyquist"):
        order_amplitudes(x, 10, [6])
    with pytest.raises(CaseError, match="orders"):
        order_amplitudes(x, 10, [np.sqrt(2)])


def test_spectral_peaks_finds_tones_in_amplitude_order():
    spec = amplitude_spectrum(_tone_sum(), FS)
    peaks = spectral_peaks(spec.frequencies, spec.amplitudes, rel_threshold=0.01)
    assert [p.frequency for p in peaks] == pytest.approx([10.0, 31.25, 60.0], abs=1e-9)
    assert [p.amplitude for p in peaks] == pytest.approx([1.5, 0.25, 0.04], abs=1e-10)
    # 0.04 / 1.5 < 0.05: the third tone falls below a 5 % threshold
    assert len(spectral_peaks(spec.frequencies, spec.amplitudes, rel_threshold=0.05)) == 2
    assert len(spectral_peaks(spec.frequencies, spec.amplitudes, max_peaks=1)) == 1


def test_peak_interpolation_off_bin_within_a_few_hundredths_of_a_bin():
    n, df = 4096, 1.0 / 4096
    for offset in (0.1, 0.25, 0.37):
        f = (200 + offset) * df
        spec = amplitude_spectrum(np.cos(2 * np.pi * f * np.arange(n)), 1.0)
        peak = spectral_peaks(spec.frequencies, spec.amplitudes)[0]
        assert abs(peak.frequency - f) < 0.03 * df


def test_incommensurate_peaks_of_two_frequency_signal():
    # base (forcing) frequency 1 Hz, second frequency sqrt(2) Hz: lines at m + n sqrt(2)
    fs, n = 16.0, 2**15
    t = np.arange(n) / fs
    w2 = np.sqrt(2.0)
    x = np.cos(2 * np.pi * t) + 0.3 * np.cos(2 * np.pi * 2 * t) + 0.5 * np.cos(2 * np.pi * w2 * t) \
        + 0.2 * np.cos(2 * np.pi * (1 + w2) * t)
    spec = amplitude_spectrum(x, fs)
    peaks = spectral_peaks(spec.frequencies, spec.amplitudes, rel_threshold=0.05)
    tol = 0.05 * (fs / n) / 1.0  # a twentieth of a bin, in units of the base frequency
    rep = peak_ratio_incommensurate(peaks, 1.0, tol=tol, qmax=8)
    off = sorted(rep.incommensurate_frequencies)
    assert off == pytest.approx([w2, 1 + w2], abs=1e-3)
    assert rep.n_incommensurate == 2
    on = [p for p in rep.peaks if p.commensurate]
    assert sorted((p.numerator, p.denominator) for p in on) == [(1, 1), (2, 1)]
    d = rep.to_dict()
    assert d["n_incommensurate"] == 2 and len(d["peaks"]) == 4


def test_rational_ratios_are_commensurate():
    rep = peak_ratio_incommensurate([0.5, 1.0, 4.0 / 3.0, 2.75], 1.0, tol=1e-9, qmax=4)
    assert not rep.any_incommensurate
    assert [(p.numerator, p.denominator) for p in rep.peaks] == [(1, 2), (1, 1), (4, 3), (11, 4)]
    # 2.75 = 11/4 needs q = 4: with qmax = 3 it is off every p/q (distance 1/12)
    rep3 = peak_ratio_incommensurate([2.75], 1.0, tol=1e-3, qmax=3)
    assert rep3.any_incommensurate
    assert rep3.peaks[0].distance == pytest.approx(1 / 12, abs=1e-12)


@pytest.mark.parametrize("window", ["boxcar", "hann", "hamming", "blackman"])
@pytest.mark.parametrize("n", [1, 2, 3, 8, 101, 4096])
def test_windows_computed_here_are_scipys(window, n):
    # the cosine-sum windows are computed without importing scipy.signal; the same values
    from scipy.signal import get_window

    from gearbif.analysis.spectrum import window_values

    np.testing.assert_allclose(window_values(window, n), get_window(window, n, fftbins=True),
                               rtol=0, atol=2e-15)   # rounding: 4.4e-16 measured


def test_other_windows_and_bad_lengths_go_to_scipy():
    from scipy.signal import get_window

    from gearbif.analysis.spectrum import window_values

    assert np.array_equal(window_values("flattop", 64), get_window("flattop", 64, fftbins=True))
    with pytest.raises(ValueError):
        window_values("hann", 0)
    with pytest.raises(ValueError):
        window_values("no-such-window", 8)
