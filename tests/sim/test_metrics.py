"""Tests for smcdesign.sim.metrics against closed-form references."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from scipy.optimize import brentq

from smcdesign.sim.metrics import (
    GainStatistics,
    TrackingMetrics,
    chatter_total_variation,
    control_bounds,
    gain_statistics,
    high_frequency_power_share,
    max_abs_error,
    overshoot_pct,
    rms_error,
    settling_time,
    steady_state_error,
    tracking_lag,
    tracking_metrics,
)

EPS = float(np.finfo(float).eps)


# --------------------------------------------------------------------------------------------
# closed-form signals
# --------------------------------------------------------------------------------------------
def second_order_step(t: np.ndarray, zeta: float, wn: float) -> np.ndarray:
    """Unit step response of wn^2 / (s^2 + 2 zeta wn s + wn^2), 0 < zeta < 1."""
    wd = wn * math.sqrt(1 - zeta**2)
    s = zeta * wn
    return 1.0 - np.exp(-s * t) * (np.cos(wd * t) + s / wd * np.sin(wd * t))


def second_order_overshoot_pct(zeta: float) -> float:
    return 100.0 * math.exp(-zeta * math.pi / math.sqrt(1 - zeta**2))


def peak_aligned_grid(zeta: float, wn: float, n_per_peak: int, n_total: int) -> np.ndarray:
    """Uniform grid from 0 on which the peak instant t_p = pi / wd is a sample point."""
    t_peak = math.pi / (wn * math.sqrt(1 - zeta**2))
    return np.arange(n_total) * (t_peak / n_per_peak)


# --------------------------------------------------------------------------------------------
# input validation
# --------------------------------------------------------------------------------------------
T10 = np.arange(10) * 0.1


@pytest.mark.parametrize(
    "call, match",
    [
        (lambda: rms_error(T10, np.zeros(10), np.zeros(9)), r"y has length 9.*t has length 10.*9"),
        (lambda: rms_error(T10, np.zeros(11), np.zeros(10)), r"r has length 11.*index is 10"),
        (
            lambda: rms_error(np.r_[0.0, 0.1, 0.2, 0.2, 0.3], np.zeros(5), np.zeros(5)),
            r"t must be strictly increasing.*t\[3\]",
        ),
        (
            lambda: chatter_total_variation(np.r_[0.0, 0.1, 0.05], np.zeros(3)),
            r"t\[2\] = 0\.05",
        ),
        (lambda: rms_error(T10, np.r_[0, 0, math.nan, np.zeros(7)], np.zeros(10)), r"r\[2\]"),
        (lambda: max_abs_error(T10, np.zeros(10), np.r_[np.zeros(9), math.inf]), r"y\[9\]"),
        (lambda: rms_error(np.r_[0.0, math.nan, 1.0], np.zeros(3), np.zeros(3)), r"t\[1\]"),
        (
            lambda: chatter_total_variation(T10, np.r_[np.zeros(4), math.nan, np.zeros(5)]),
            r"u\[4\]",
        ),
        (lambda: control_bounds([1.0, math.nan]), r"u\[1\]"),
        (lambda: gain_statistics([1.0, 2.0, math.nan]), r"K\[2\]"),
        (lambda: gain_statistics([]), "K must contain at least one"),
        (lambda: rms_error(np.zeros((2, 5)), np.zeros(5), np.zeros(5)), "t must be a 1-D"),
        (lambda: rms_error([0.0], [0.0], [0.0]), "at least 2 samples"),
        (lambda: rms_error(T10, np.zeros(10), np.zeros(10), t_start=5.0), "t_start = 5.0"),
        (lambda: steady_state_error(T10, np.zeros(10), np.zeros(10), window=2.0), "window"),
        (lambda: steady_state_error(T10, np.zeros(10), np.zeros(10), window=0.0), "window"),
        (lambda: overshoot_pct(T10, np.zeros(10), 1.0, 1.0), "final must differ"),
        (lambda: settling_time(T10, np.zeros(10), 1.0, band=1.5, initial=0.0), "band"),
        (lambda: settling_time(T10, np.zeros(10), 1.0, initial=0.0, t_step=2.0), "t_step"),
        (lambda: high_frequency_power_share(T10, np.arange(10.0), 5.0), "Nyquist"),
        (lambda: high_frequency_power_share(T10, np.arange(10.0), -1.0), "cutoff_hz"),
        (lambda: tracking_lag(T10, np.arange(10.0), np.arange(10.0), max_lag=-1.0), "max_lag"),
    ],
)
def test_validation_errors_name_argument_and_index(call, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        call()


# --------------------------------------------------------------------------------------------
# error magnitudes
# --------------------------------------------------------------------------------------------
def test_rms_of_pure_sine_error_is_amplitude_over_sqrt2() -> None:
    A, f, fs, periods = 3e-9, 2.0, 10_000.0, 3
    t = np.arange(int(periods * fs / f)) / fs  # whole periods, endpoint excluded
    r = A * np.sin(2 * np.pi * f * t)
    # Discrete identity sum_{n<N} sin^2(2 pi m n / N) = N / 2 (0 < m < N/2), so the sampled RMS
    # is exactly A / sqrt(2); only rounding remains (pairwise summation: ~log2(N) eps).
    assert rms_error(t, r, np.zeros_like(r)) == pytest.approx(A / math.sqrt(2), rel=1e-12)
    assert rms_error(t, np.zeros_like(r), r) == pytest.approx(A / math.sqrt(2), rel=1e-12)
    # grid contains the peaks t = (k + 1/4) / f, so the maximum is A up to rounding of sin
    assert max_abs_error(t, r, np.zeros_like(r)) == pytest.approx(A, rel=1e-12)


def test_t_start_excludes_transient() -> None:
    t = np.linspace(0.0, 1.0, 1001)
    e = np.where(t < 0.5, 1e-3, 2e-9)  # big transient, then a constant 2 nm error
    r = np.full_like(t, 1e-6)
    y = r - e
    # r - (r - e) recovers e = 2e-9 up to eps * 1e-6 (rounding of y), i.e. ~1e-13 relative
    assert rms_error(t, r, y, t_start=0.5) == pytest.approx(2e-9, rel=1e-9)
    assert max_abs_error(t, r, y, t_start=0.5) == pytest.approx(2e-9, rel=1e-9)
    assert max_abs_error(t, r, y) == pytest.approx(1e-3, rel=1e-12)
    # without t_start: 500 samples (t < 0.5) of 1e-3 and 501 of 2e-9 out of 1001
    expected = math.sqrt((500 * 1e-6 + 501 * 4e-18) / 1001)
    assert rms_error(t, r, y) == pytest.approx(expected, rel=1e-12)


def test_steady_state_error_mean_over_final_window() -> None:
    t = np.linspace(0.0, 2.0, 2001)  # dt = 1 ms
    r = np.ones_like(t)
    y = np.where(t < 1.8, 0.0, 1.0 - 5e-3)  # error 1 before 1.8 s, then exactly 5e-3
    # default window = last 10 % of the 2 s record = [1.8, 2.0]
    assert steady_state_error(t, r, y) == pytest.approx(5e-3, rel=1e-12)
    # a 0.5 s window contains 300 samples at error 1 and 201 at 5e-3 (t = 1.5 ... 2.0)
    expected = (300 * 1.0 + 201 * 5e-3) / 501
    assert steady_state_error(t, r, y, window=0.5) == pytest.approx(expected, rel=1e-12)
    # sign convention e = r - y
    assert steady_state_error(t, y, r) == pytest.approx(-5e-3, rel=1e-12)


# --------------------------------------------------------------------------------------------
# tracking lag
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("lag_samples", [3.37, -12.81, 0.5, 0.0, 41.2])
def test_lag_of_shifted_sine_recovered_to_a_fraction_of_a_sample(lag_samples: float) -> None:
    fs, f = 10_000.0, 2.0
    t = np.arange(0.0, 1.3, 1.0 / fs)  # deliberately not a whole number of periods
    tau = lag_samples / fs
    r = 1e-6 * np.sin(2 * np.pi * f * t)
    y = 2e-9 + 0.8e-6 * np.sin(2 * np.pi * f * (t - tau))  # delayed, scaled and offset copy
    est = tracking_lag(t, r, y)
    # Parabolic refinement of a cos-shaped peak is biased by tan(w d)/(2 tan(w/2)) - d = O(w^2)
    # (~1e-6 sample at w = 2 pi f / fs = 1.3e-3 rad/sample); the finite-overlap Pearson
    # normalisation adds ~1e-4 sample.  1e-3 sample leaves margin, and is 500x tighter than
    # the +-0.5 sample an unrefined integer lag would give.
    assert abs(est - tau) * fs < 1e-3


def test_lag_sign_convention_and_delay_of_broadband_signal() -> None:
    rng = np.random.default_rng(12345)
    dt = 1e-4
    x = np.convolve(rng.standard_normal(6000), np.ones(15) / 15, mode="same")
    t = np.arange(4000) * dt
    r = x[1000:5000]
    for k in (7, -4, 25):
        y = x[1000 - k : 5000 - k]  # y[n] = x[n + 1000 - k] = r[n - k]: y lags r by k samples
        est = tracking_lag(t, r, y) / dt
        # y is an exact delayed copy, so rho = 1 exactly at the integer lag; the parabolic step
        # can only be moved by the asymmetry rho[k-1] - rho[k+1] of the sampled correlation,
        # O(1/sqrt(N)) of the curvature for N = 4000 -> < 0.05 sample.
        assert round(est) == k
        assert abs(est - k) < 0.05


def test_periodic_lag_ambiguity_resolved_towards_zero() -> None:
    t = np.arange(0.0, 3.0, 1e-3)
    r = np.sin(2 * np.pi * 2.0 * t)  # period 0.5 s: peaks at tau + m * 0.5 s all have rho = 1
    y = np.sin(2 * np.pi * 2.0 * (t - 0.0123))
    assert tracking_lag(t, r, y) == pytest.approx(0.0123, abs=1e-6)  # 1e-3 sample, see above
    y_far = np.sin(2 * np.pi * 2.0 * (t - 0.3))  # equivalent to a lead of 0.2 s
    assert tracking_lag(t, r, y_far) == pytest.approx(-0.2, abs=1e-6)
    # restricting the search forces the other branch out of range
    assert tracking_lag(t, r, y, max_lag=0.05) == pytest.approx(0.0123, abs=1e-6)


def test_lag_on_nonuniform_grid_and_constant_signal() -> None:
    rng = np.random.default_rng(7)
    n, dt = 4000, 1e-3
    t = np.cumsum(np.r_[0.0, dt * (1 + 0.3 * (rng.random(n - 1) - 0.5))])
    tau = 2.7e-3
    r = np.sin(2 * np.pi * 6.0 * t)
    y = np.sin(2 * np.pi * 6.0 * (t - tau))
    mean_dt = (t[-1] - t[0]) / (n - 1)
    # After linear interpolation onto a uniform grid the signals carry an interpolation error of
    # relative size (w dt)^2 / 8 ~ 2e-4 (w dt = 0.038 rad); as a timing error that is
    # (w dt) / 8 ~ 5e-3 sample.  0.02 sample is 4x that bound.
    assert abs(tracking_lag(t, r, y) - tau) / mean_dt < 0.02
    assert math.isnan(tracking_lag(t, r, np.ones(n)))


# --------------------------------------------------------------------------------------------
# overshoot and settling
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("zeta", [0.1, 0.3, 0.5, 0.7, 0.9])
def test_overshoot_of_second_order_step_matches_closed_form(zeta: float) -> None:
    wn, y0, step = 2 * np.pi * 50.0, 1e-6, 3e-6
    t = peak_aligned_grid(zeta, wn, n_per_peak=500, n_total=5000)
    y = y0 + step * second_order_step(t, zeta, wn)
    # t_p is a grid point, so the sampled maximum is the true one; only rounding of exp/cos of
    # arguments up to ~30 remains, ~1e-14 relative to the step -> 1e-12 % absolute.
    expected = second_order_overshoot_pct(zeta)
    assert overshoot_pct(t, y, y0, y0 + step) == pytest.approx(expected, abs=1e-9)
    # negative step: mirror image, same overshoot
    y_neg = y0 - step * second_order_step(t, zeta, wn)
    assert overshoot_pct(t, y_neg, y0, y0 - step) == pytest.approx(expected, abs=1e-9)


@settings(max_examples=40, deadline=None)
@given(zeta=st.floats(0.05, 0.95), step=st.floats(-1e-3, 1e-3))
def test_overshoot_property_second_order(zeta: float, step: float) -> None:
    assume(abs(step) > 1e-9)
    wn = 100.0
    t = peak_aligned_grid(zeta, wn, n_per_peak=200, n_total=600)
    y = step * second_order_step(t, zeta, wn)
    # same rounding argument as above
    assert overshoot_pct(t, y, 0.0, step) == pytest.approx(
        second_order_overshoot_pct(zeta), abs=1e-9
    )


def test_no_overshoot_gives_zero() -> None:
    t = np.linspace(0, 1, 1001)
    y = 1 - np.exp(-t / 0.05)  # first order never passes 1
    assert overshoot_pct(t, y, 0.0, 1.0) == 0.0
    assert overshoot_pct(t, -y, 0.0, -1.0) == 0.0
    assert overshoot_pct(t, 0.5 * y, 0.0, 1.0) == 0.0  # never reaches the target either


@pytest.mark.parametrize("band", [0.02, 0.05, 0.005])
@pytest.mark.parametrize("direction", [1.0, -1.0])
def test_settling_time_of_first_order_response(band: float, direction: float) -> None:
    tau, dt = 0.01, 1e-4
    t = np.arange(0.0, 0.2, dt)
    y0, y1 = 2e-6, 2e-6 + direction * 1e-6
    y = y1 + (y0 - y1) * np.exp(-t / tau)
    # |e| = |y1 - y0| exp(-t/tau) enters band*|step| at t = tau ln(1/band).  Linear
    # interpolation of the convex exponential between samples puts the chord above the curve by
    # <= dt^2/8 max|e''|; divided by the slope |e'| this is a time error <= dt^2/(8 tau)
    # * exp(dt/tau) (e''/|e'| = 1/tau, ratio of max to min over one sample).
    tol = dt**2 / (8 * tau) * math.exp(dt / tau) + 1e-12
    assert settling_time(t, y, y1, band=band, initial=y0) == pytest.approx(
        tau * math.log(1 / band), abs=tol
    )
    assert tol < 0.01 * dt  # i.e. the test resolves the crossing to 1 % of a sample


def test_settling_time_relative_to_step_instant_and_default_initial() -> None:
    tau, dt, ts = 0.01, 1e-4, 0.05
    t = np.arange(0.0, 0.3, dt)
    y = np.where(t < ts, 0.0, 1.0 - np.exp(-(t - ts) / tau))
    tol = dt**2 / (8 * tau) * math.exp(dt / tau) + 1e-12  # as in the first-order test
    # initial defaults to y[0] = 0; the time is measured from t_step
    assert settling_time(t, y, 1.0, t_step=ts) == pytest.approx(tau * math.log(50), abs=tol)
    # measured from t[0] it includes the dead time
    assert settling_time(t, y, 1.0) == pytest.approx(ts + tau * math.log(50), abs=tol)


def test_settling_time_of_second_order_response_against_root_finding() -> None:
    zeta, wn, band = 0.3, 2 * np.pi * 20.0, 0.02
    dt = 1e-4
    t = np.arange(0.0, 1.0, dt)
    y = second_order_step(t, zeta, wn)
    est = settling_time(t, y, 1.0, band=band, initial=0.0)
    # independent reference: last crossing of |y - 1| = band, by root finding on the closed form
    out = np.flatnonzero(np.abs(y - 1.0) > band)
    i = int(out[-1])
    sign = np.sign(y[i] - 1.0)
    t_ref = brentq(
        lambda s: float(second_order_step(np.array(s), zeta, wn)) - 1.0 - sign * band,
        t[i],
        t[i + 1],
        xtol=1e-15,
    )
    # linear-interpolation error: dt^2/8 max|y''| / |y'(t_ref)|, with
    # y' = wn^2/wd e^{-s t} sin(wd t) and |y''| <= wn^3/wd e^{-s t} (closed form)
    wd, s = wn * math.sqrt(1 - zeta**2), zeta * wn
    slope = abs(wn**2 / wd * math.exp(-s * t_ref) * math.sin(wd * t_ref))
    curv = wn**3 / wd * math.exp(-s * t[i])
    assert est == pytest.approx(t_ref, abs=dt**2 / 8 * curv / slope + 1e-12)


def test_settling_time_not_settled_and_always_settled() -> None:
    t = np.linspace(0.0, 1.0, 101)
    assert math.isnan(settling_time(t, np.linspace(0.0, 0.5, 101), 1.0, initial=0.0))
    assert settling_time(t, np.full(101, 1.0), 1.0, initial=0.0) == 0.0


# --------------------------------------------------------------------------------------------
# control effort and chattering
# --------------------------------------------------------------------------------------------
def test_control_bounds() -> None:
    assert control_bounds([0.5, -2.0, 3.25, 1.0]) == (-2.0, 3.25)


def test_total_variation_of_square_wave() -> None:
    a, f, m, M = 1.5, 50.0, 4, 40  # amplitude V, Hz, whole periods, samples per half period
    dt = 1.0 / (2 * f * M)
    n = np.arange(2 * m * M)
    t = n * dt
    u = a * (-1.0) ** (n // M)
    # 2m - 1 jumps of 2a inside the record, divided by its duration (N - 1) dt
    expected = (2 * m - 1) * 2 * a / ((n.size - 1) * dt)
    assert chatter_total_variation(t, u) == pytest.approx(expected, rel=1e-13)
    # for long records this tends to 4 a f
    assert expected == pytest.approx(4 * a * f, rel=0.15)


def test_total_variation_of_ramp_is_its_slope() -> None:
    t = np.linspace(0.0, 2.0, 501)
    assert chatter_total_variation(t, -3.0 * t + 1.0) == pytest.approx(3.0, rel=1e-12)


@settings(max_examples=60, deadline=None)
@given(
    u=st.lists(st.floats(-10, 10), min_size=2, max_size=200),
    alpha=st.floats(-5, 5),
    c=st.floats(-5, 5),
)
def test_total_variation_properties(u: list[float], alpha: float, c: float) -> None:
    arr = np.array(u)
    t = np.arange(arr.size) * 1e-3
    tv = chatter_total_variation(t, arr)
    duration = t[-1] - t[0]
    # homogeneity and shift invariance (rounding: one ulp per term of the sum)
    slack = 4 * EPS * arr.size * (np.abs(arr).max() + abs(c)) / duration
    assert chatter_total_variation(t, alpha * arr) == pytest.approx(
        abs(alpha) * tv, abs=slack * abs(alpha) + 1e-300
    )
    assert chatter_total_variation(t, arr + c) == pytest.approx(tv, abs=slack)
    # the total variation is at least the net change
    assert tv >= abs(arr[-1] - arr[0]) / duration - slack


def test_high_frequency_share_of_two_bin_aligned_tones() -> None:
    fs, n = 1000.0, 4000  # 0.25 Hz bins
    t = np.arange(n) / fs
    a, b = 1.0, 0.2
    u = 3.0 + a * np.sin(2 * np.pi * 5.0 * t) + b * np.sin(2 * np.pi * 200.0 * t + 0.3)
    # For bin-aligned tones the Hann window spreads each tone over bins k-1, k, k+1 with the same
    # weights, and tones > 2 bins apart do not interact, so the share is exactly the power
    # ratio b^2 / (a^2 + b^2); only rounding remains.  The mean (3 V) is removed first.
    expected = b**2 / (a**2 + b**2)
    for window in ("hann", "boxcar"):
        assert high_frequency_power_share(t, u, 50.0, window=window) == pytest.approx(
            expected, rel=1e-10
        )
    assert high_frequency_power_share(t, u, 300.0) == pytest.approx(0.0, abs=1e-20)
    assert high_frequency_power_share(t, u, 1.0) == pytest.approx(1.0, rel=1e-12)
    assert math.isnan(high_frequency_power_share(t, np.full(n, 2.0), 50.0))


# --------------------------------------------------------------------------------------------
# gain statistics
# --------------------------------------------------------------------------------------------
def test_gain_statistics() -> None:
    K = np.array([1.0, 3.0, 2.0, 6.0, 4.0])
    gs = gain_statistics(K)
    assert gs == GainStatistics(mean=3.2, max=6.0, min=1.0, std=gs.std, final=4.0)
    # population std: sqrt(mean((K - 3.2)^2)) = sqrt(14.8 / 5)
    assert gs.std == pytest.approx(math.sqrt(14.8 / 5), rel=1e-14)
    assert gs.mean == pytest.approx(3.2, rel=1e-15)
    assert gs.to_dict() == {"mean": gs.mean, "max": 6.0, "min": 1.0, "std": gs.std, "final": 4.0}
    with pytest.raises(ValueError, match="GainStatistics.min"):
        GainStatistics(mean=1.0, max=0.0, min=1.0, std=0.0, final=1.0)


# --------------------------------------------------------------------------------------------
# properties of the error metrics
# --------------------------------------------------------------------------------------------
signals = st.lists(st.floats(-1e-3, 1e-3), min_size=2, max_size=100)


@settings(max_examples=80, deadline=None)
@given(r=signals, data=st.data())
def test_error_metric_properties(r: list[float], data: st.DataObject) -> None:
    y = data.draw(st.lists(st.floats(-1e-3, 1e-3), min_size=len(r), max_size=len(r)))
    c = data.draw(st.floats(-1e-3, 1e-3))
    t = np.arange(len(r)) * 1e-3
    ra, ya = np.array(r), np.array(y)
    rms = rms_error(t, ra, ya)
    mx = max_abs_error(t, ra, ya)
    assert rms <= mx * (1 + 4 * EPS)  # RMS never exceeds the max (rounding of sqrt/mean)
    assert rms_error(t, ya, ra) == rms  # symmetric (squares of negated differences)
    # shifting both signals changes r - y only by rounding of the additions (~eps * 2e-3)
    assert rms_error(t, ra + c, ya + c) == pytest.approx(rms, abs=8 * EPS * 2e-3)


@settings(max_examples=60, deadline=None)
@given(
    y=st.lists(st.floats(-10, 10), min_size=2, max_size=50),
    initial=st.floats(-5, 5),
    final=st.floats(-5, 5),
)
def test_overshoot_mirror_symmetry(y: list[float], initial: float, final: float) -> None:
    assume(abs(final - initial) > 1e-6)
    t = np.arange(len(y), dtype=float)
    ya = np.array(y)
    ov = overshoot_pct(t, ya, initial, final)
    assert ov >= 0.0
    assert overshoot_pct(t, -ya, -initial, -final) == ov  # exact: only signs flip


@settings(max_examples=25, deadline=None)
@given(shift=st.integers(-30, 30), seed=st.integers(0, 2**32 - 1))
def test_integer_lag_property(shift: int, seed: int) -> None:
    rng = np.random.default_rng(seed)
    x = np.convolve(rng.standard_normal(2200), np.ones(10) / 10, mode="same")
    r = x[100:2100]
    y = x[100 - shift : 2100 - shift]  # y lags r by `shift` samples
    t = np.arange(r.size) * 1e-3
    est = tracking_lag(t, r, y, max_lag=0.05) / 1e-3
    # exact copy -> rho = 1 at the integer lag; refinement bias < 0.1 sample (see broadband test,
    # looser here because N = 2000 is smaller)
    assert abs(est - shift) < 0.1


# --------------------------------------------------------------------------------------------
# bundle
# --------------------------------------------------------------------------------------------
FIELDS = [
    "rms_error_nm",
    "max_error_nm",
    "steady_state_error_nm",
    "overshoot_pct",
    "u_min_V",
    "u_max_V",
    "chatter_tv_V_per_s",
    "K_mean_V",
    "K_max_V",
    "tracking_lag_s",
    "settling_time_s",
    "hf_power_share",
]


def test_field_names() -> None:
    assert [f.name for f in dataclasses.fields(TrackingMetrics)] == FIELDS


def test_tracking_metrics_step_test() -> None:
    dt, t_step, zeta, wn = 1e-4, 0.02, 0.5, 2 * np.pi * 30.0
    t = np.arange(0.0, 0.5, dt)
    step = 1e-6
    r = np.where(t >= t_step, step, 0.0)
    y = np.where(t >= t_step, step * second_order_step(t - t_step, zeta, wn), 0.0)
    u = 0.1 * (-1.0) ** (np.arange(t.size) // 10)
    K = np.linspace(1.0, 2.0, t.size)
    m = tracking_metrics(t, r, y, u, K, hf_cutoff_hz=100.0)
    assert m.rms_error_nm == pytest.approx(1e9 * rms_error(t, r, y), rel=1e-12)
    assert m.max_error_nm == pytest.approx(1e9 * step, rel=1e-12)  # at the step instant
    assert m.steady_state_error_nm == pytest.approx(1e9 * steady_state_error(t, r, y), rel=1e-12)
    # grid is not aligned with the peak here: sampled peak within dt^2/2 max|y''| of the true
    # one, |y''| <= wn^2 / sqrt(1 - zeta^2) -> 100 * (dt^2/2) * wn^2 / sqrt(1-zeta^2) percent
    ov_tol = 100 * dt**2 / 2 * wn**2 / math.sqrt(1 - zeta**2)
    assert m.overshoot_pct == pytest.approx(second_order_overshoot_pct(zeta), abs=ov_tol)
    assert m.settling_time_s == pytest.approx(
        settling_time(t, y, step, 0.02, 0.0, t_step=t_step), rel=1e-12
    )  # t_step detected from r
    assert (m.u_min_V, m.u_max_V) == (-0.1, 0.1)
    assert m.chatter_tv_V_per_s == pytest.approx(chatter_total_variation(t, u), rel=1e-12)
    assert m.K_mean_V == pytest.approx(1.5, rel=1e-12) and m.K_max_V == 2.0
    assert 0.0 <= m.hf_power_share <= 1.0
    d = m.to_dict()
    assert list(d) == FIELDS and all(isinstance(v, float) for v in d.values())
    assert TrackingMetrics.from_dict(json.loads(json.dumps(d))) == m


def test_tracking_metrics_sine_test_is_json_safe() -> None:
    fs, f, tau = 10_000.0, 2.0, 1.5e-4
    t = np.arange(0.0, 1.0, 1.0 / fs)
    r = 1e-6 * np.sin(2 * np.pi * f * t)
    y = 1e-6 * np.sin(2 * np.pi * f * (t - tau))
    u = np.cos(2 * np.pi * f * t)
    m = tracking_metrics(t, r, y, u, step=False, max_lag=0.1)
    assert math.isnan(m.overshoot_pct) and math.isnan(m.settling_time_s)
    assert math.isnan(m.K_mean_V) and math.isnan(m.hf_power_share)
    assert m.tracking_lag_s == pytest.approx(tau, abs=1e-3 / fs)  # 1e-3 sample, see lag tests
    # error of a delayed sine: amplitude 2 A sin(w tau / 2); whole periods -> RMS / sqrt(2)
    amp = 2e-6 * math.sin(2 * np.pi * f * tau / 2)
    assert m.rms_error_nm == pytest.approx(1e9 * amp / math.sqrt(2), rel=1e-9)
    d = m.to_dict()
    for key in ("overshoot_pct", "settling_time_s", "K_mean_V", "K_max_V", "hf_power_share"):
        assert d[key] is None
    text = json.dumps(d, allow_nan=False)  # would raise on NaN
    back = TrackingMetrics.from_dict(json.loads(text))
    assert back.to_dict() == d


def test_tracking_metrics_scale_and_errors() -> None:
    t = np.linspace(0.0, 1.0, 101)
    r = np.where(t >= 0.1, 1.0, 0.0)
    y = np.where(t >= 0.1, 0.9, 0.0)
    u = np.zeros_like(t)
    m = tracking_metrics(t, r, y, u, scale=1.0)
    assert m.steady_state_error_nm == pytest.approx(0.1, rel=1e-12)
    assert math.isnan(m.settling_time_s)  # stays 10 % off: never inside the 2 % band
    with pytest.raises(ValueError, match="step=True"):
        tracking_metrics(t, np.zeros_like(t), y, u)
    with pytest.raises(ValueError, match="initial"):
        tracking_metrics(t, r, y, u, step=False, initial=0.0)
    with pytest.raises(ValueError, match="K has length 3"):
        tracking_metrics(t, r, y, u, [1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match="scale"):
        tracking_metrics(t, r, y, u, scale=0.0)
    with pytest.raises(ValueError, match=r"u\[5\]"):
        tracking_metrics(t, r, y, np.r_[np.zeros(5), math.nan, np.zeros(95)])


def test_tracking_metrics_validation() -> None:
    good = dict.fromkeys(FIELDS, 1.0)
    TrackingMetrics(**good)
    with pytest.raises(ValueError, match=r"rms_error_nm.*>= 0 nm"):
        TrackingMetrics(**{**good, "rms_error_nm": -1.0})
    with pytest.raises(ValueError, match="hf_power_share"):
        TrackingMetrics(**{**good, "hf_power_share": 1.5})
    with pytest.raises(ValueError, match="chatter_tv_V_per_s.*finite or NaN"):
        TrackingMetrics(**{**good, "chatter_tv_V_per_s": math.inf})
    with pytest.raises(ValueError, match="u_min_V"):
        TrackingMetrics(**{**good, "u_min_V": 2.0})
    with pytest.raises(ValueError, match=r"unknown keys \['rms_nm'\]"):
        TrackingMetrics.from_dict({**good, "rms_nm": 1.0})


def test_tracking_lag_of_a_two_period_sine_is_not_a_full_period() -> None:
    """Regression: over 1 s of a 2 Hz sine whose start carries a decaying 40 Hz ripple (a
    controller's start-up transient), searching lags up to half the record found one
    period (0.5 s) instead of the 0.2 ms delay; the default search is a tenth of it."""
    from smcdesign.sim.metrics import tracking_lag

    t = np.arange(5000) * 2e-4
    r = 1e-6 * np.sin(2 * np.pi * 2.0 * t)
    ripple = 3e-7 * np.exp(-t / 0.2) * np.sin(2 * np.pi * 40.0 * t)
    y = 1e-6 * np.sin(2 * np.pi * 2.0 * (t - 2e-4)) + ripple
    assert tracking_lag(t, r, y, max_lag=0.5) == pytest.approx(0.5, abs=1e-3)  # the trap
    # 0.2 ms: the ripple biases the correlation peak by less than one sample (0.2 ms)
    assert abs(tracking_lag(t, r, y) - 2e-4) < 2e-4
