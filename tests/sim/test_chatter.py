"""Chatter metrics (smcdesign.sim.chatter) on signals of known amplitude and frequency."""

from __future__ import annotations

import math

import numpy as np
import pytest

from smcdesign.sim.chatter import CHATTER_UNITS, ChatterMetrics, band_rms, chatter_metrics

FS = 5000.0  # the rig's 5 kHz sampling
T = np.arange(5000) / FS  # 1 s, the study's sine test


def square(a: float, n_per: int, n: int = 5000) -> np.ndarray:
    """±a square wave with exactly ``n_per`` (even) samples per period, +a first."""
    k = np.arange(n)
    return np.where((k % n_per) < n_per // 2, a, -a)


def sampled_square_fundamental(a: float, n_per: int) -> float:
    """Closed form: peak amplitude of the fundamental of the *sampled* ±a square wave with
    N samples per period, 4a / (N sin(π/N)) (its DFT bin 1: 2a / sin(π/N), times 2/N); → 4a/π
    as N → ∞. Aliased harmonics are part of the sampled sequence, so this is exact."""
    return 4 * a / (n_per * math.sin(math.pi / n_per))


@pytest.mark.parametrize("n_per", [8, 10, 20])  # 625, 500, 250 Hz
@pytest.mark.parametrize("a", [0.015, 0.2])
def test_square_wave_frequency_amplitude_and_rms_match_closed_form(a: float, n_per: int) -> None:
    f0 = FS / n_per
    # on top of a 2 Hz command of 0.3 V, as on the rig's sine test
    u = 0.3 * np.sin(2 * np.pi * 2.0 * T) + square(a, n_per)
    m = chatter_metrics(T, u, cutoff_hz=100.0)
    # frequency: power centroid of a Hann-windowed tone's symmetric main lobe; 1e-4 of f0
    # is far below the 4.9 Hz Welch bin and far above rounding
    assert m.frequency_hz == pytest.approx(f0, rel=1e-4)
    assert m.band_low_hz == pytest.approx(f0 / math.sqrt(2), rel=0.02)  # one Welch bin
    # amplitude: the band holds only the fundamental (the next DFT line is 3 f0, beyond the
    # octave); 2e-3 covers the Butterworth passband at the band centre and the filter's end
    # transients over the 1 s record
    assert m.amplitude_V == pytest.approx(sampled_square_fundamental(a, n_per), rel=2e-3)
    # everything above the cutoff: the whole square wave (rms a, its mean over whole
    # periods is 0); 2e-3 for the same end transients
    assert m.hf_rms_V == pytest.approx(a, rel=2e-3)
    # TV of the square wave alone: 2a per jump, 2 jumps per period less the one at the end
    jumps = 2 * a * (2 * 5000 // n_per - 1)
    tv = chatter_metrics(T, square(a, n_per)).tv_V_per_s
    assert tv == pytest.approx(jumps / (T[-1] - T[0]), rel=1e-12)  # rounding only


def test_square_wave_fundamental_tends_to_four_a_over_pi() -> None:
    a = 0.05
    m = chatter_metrics(T, square(a, 20))  # 250 Hz, 20 samples per period
    # N = 20: (π/N)/sin(π/N) = 1.0041 above 4a/π; 1 % would miss a factor-2 or √2 slip
    assert m.amplitude_V == pytest.approx(4 * a / math.pi, rel=0.01)


def test_band_passed_sine_amplitude_and_caused_vibration() -> None:
    f0, A, B = 777.7, 0.01, 3e-9  # not bin-aligned on purpose
    u = A * np.sin(2 * np.pi * f0 * T + 0.4) + 0.3 * np.sin(2 * np.pi * 2.0 * T)
    e = B * np.sin(2 * np.pi * f0 * T + 1.0) + 1e-7 * np.sin(2 * np.pi * 2.0 * T)
    m = chatter_metrics(T, u, e)
    assert m.frequency_hz == pytest.approx(f0, rel=1e-4)  # see the square-wave test
    # 1e-3: filter end transients over a record that is not a whole number of periods
    assert m.amplitude_V == pytest.approx(A, rel=1e-3)
    # the error's band rms is B/√2 [nm]; the 100 nm, 2 Hz part is rejected (a leak of
    # 1e-5 of it would already be 1 nm, 50 % of the answer). 2e-3: end effects of the
    # zero-phase filter (the odd extension matches value and slope at the record's ends, not
    # curvature), up to 1.3e-3 for this tone depending on its phase
    assert m.vibration_nm == pytest.approx(1e9 * B / math.sqrt(2), rel=2e-3)
    assert m.hf_error_nm == pytest.approx(1e9 * B / math.sqrt(2), rel=2e-3)
    # an error at another frequency is outside the band: the vibration drops, the hf part not
    e2 = B * np.sin(2 * np.pi * 400.0 * T)
    m2 = chatter_metrics(T, u, e2)
    # 400 Hz is half an octave below the band's edge: the 8-pole band-pass passes < 1 %
    assert m2.vibration_nm < 0.01 * 1e9 * B
    assert m2.hf_error_nm == pytest.approx(1e9 * B / math.sqrt(2), rel=2e-3)


def test_band_is_the_dominant_peak_and_ignores_weaker_lines() -> None:
    u = 0.02 * np.sin(2 * np.pi * 800.0 * T) + 0.005 * np.sin(2 * np.pi * 300.0 * T)
    m = chatter_metrics(T, u)
    assert m.frequency_hz == pytest.approx(800.0, rel=1e-4)
    assert m.amplitude_V == pytest.approx(0.02, rel=1e-3)  # the 300 Hz line is 1.4 oct. off
    # the hf rms holds both lines, sqrt((0.02² + 0.005²) / 2) (the 100 Hz high-pass passes
    # 300 Hz with 1 − 1.5e-4 of its amplitude)
    assert m.hf_rms_V == pytest.approx(math.sqrt((0.02**2 + 0.005**2) / 2), rel=1e-3)


def test_nyquist_limit_cycle_uses_a_high_pass() -> None:
    a = 0.01
    u = a * (-1.0) ** np.arange(T.size)  # sign flips every sample
    m = chatter_metrics(T, u)
    assert m.band_high_hz == pytest.approx(FS / 2)
    # the alternating sequence has rms a; a high-pass has unit gain at Nyquist
    assert m.amplitude_V == pytest.approx(math.sqrt(2) * a, rel=1e-3)
    assert m.frequency_hz > 0.95 * FS / 2


def test_no_switching_gives_zero_amplitude_and_nan_frequency() -> None:
    u = 0.3 * np.sin(2 * np.pi * 2.0 * T)
    m = chatter_metrics(T, u, np.zeros_like(T))
    # the 2 Hz command leaks < 1e-7 V above 100 Hz (1e-4 of a 1 mV switching band): the
    # padding keeps the record's ends out of the band
    assert m.hf_rms_V < 1e-7
    assert m.amplitude_V < 1e-7
    assert m.vibration_nm == 0.0
    m0 = chatter_metrics(T, np.full(T.size, 0.2))
    assert math.isnan(m0.frequency_hz) and m0.amplitude_V == 0.0
    assert m0.to_dict()["frequency_hz"] is None


def test_to_dict_prefix_and_units() -> None:
    m = chatter_metrics(T, square(0.01, 10), np.zeros_like(T))
    d = m.to_dict("chatter_")
    assert set(d) == {"chatter_" + k for k in CHATTER_UNITS}
    assert isinstance(m, ChatterMetrics)


def test_band_rms_closed_form_and_validation() -> None:
    x = 0.3 * np.sin(2 * np.pi * 2.0 * T) + 0.01 * np.sin(2 * np.pi * 750.0 * T)
    # rms of the 750 Hz line, 0.01/√2; 1e-3 for end transients
    assert band_rms(T, x, 530.0, 1060.0) == pytest.approx(0.01 / math.sqrt(2), rel=1e-3)
    # low-pass to 10 Hz keeps the 2 Hz line only
    assert band_rms(T, x, None, 10.0) == pytest.approx(0.3 / math.sqrt(2), rel=1e-3)
    with pytest.raises(ValueError, match="high_hz"):
        band_rms(T, x, 500.0, 400.0)
    with pytest.raises(ValueError, match="low_hz"):
        band_rms(T, x, 3000.0)


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"u": np.r_[np.zeros(99), np.nan]}, r"u\[99\]"),
    ({"e": np.zeros(50)}, "e has length 50"),
    ({"cutoff_hz": -1.0}, "cutoff_hz"),
    ({"cutoff_hz": 2490.0}, "cutoff_hz"),
    ({"nperseg": 4}, "nperseg"),
])
def test_bad_input_names_the_argument(kwargs: dict, match: str) -> None:
    t = np.arange(100) / FS
    args = {"u": np.zeros(100), "e": None, **kwargs}
    with pytest.raises(ValueError, match=match):
        chatter_metrics(t, args.pop("u"), args.pop("e"), **args)
