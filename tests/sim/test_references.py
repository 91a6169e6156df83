"""Tests for smcdesign.sim.references: closed-form values, finite-difference derivative checks,
serialisation round trips and validation."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from smcdesign.sim.references import (
    Reference,
    SCurve,
    SCurveOrder,
    Sequence,
    Sine,
    SineMode,
    Step,
    reference_from_dict,
)

EPS = float(np.finfo(float).eps)


# --------------------------------------------------------------------------------------------
# finite-difference helpers with explicit error bounds
# --------------------------------------------------------------------------------------------
def central_difference(f, t: np.ndarray, h: float) -> np.ndarray:
    return (f(t + h) - f(t - h)) / (2.0 * h)


def fd_tolerance(
    h: float, d3_bound: float, value_bound: float, slope_bound: float, t_bound: float
) -> float:
    """Error bound of the central difference (f(t+h) - f(t-h)) / 2h as an estimate of f'(t).

    * truncation (Taylor, Lagrange remainder): <= h**2 / 6 * max|f'''| (``d3_bound``);
    * rounding of the two function values, each within a few ulp (taken as 4 eps) of
      max|f| (``value_bound``), plus the rounding of the abscissae t +- h (and of phases such
      as w*(t - t0)), ~eps*|t|, which moves f by up to 4 eps |t| max|f'| (``t_bound``,
      ``slope_bound``).  Dividing the sum of two such errors by 2h gives the second term.
    """
    return h * h / 6.0 * d3_bound + 4.0 * EPS * (value_bound + t_bound * slope_bound) / h


def velocity(ref: Reference):
    return lambda t: ref.evaluate(t)[1]


# Bounds on the polynomial derivatives on [0, 1] via the triangle inequality (sum of the
# absolute coefficients), written independently of the implementation.
# quintic s = 10x^3 - 15x^4 + 6x^5:          s''' = 60 - 360x + 360x^2,  s'''' = -360 + 720x
# septic  s = 35x^4 - 84x^5 + 70x^6 - 20x^7: s''' = 840x - 5040x^2 + 8400x^3 - 4200x^4,
#                                            s'''' = 840 - 10080x + 25200x^2 - 16800x^3
S3_BOUND = {5: 60 + 360 + 360, 7: 840 + 5040 + 8400 + 4200}
S4_BOUND = {5: 360 + 720, 7: 840 + 10080 + 25200 + 16800}


# --------------------------------------------------------------------------------------------
# Step
# --------------------------------------------------------------------------------------------
def test_step_values_and_zero_derivatives() -> None:
    ref = Step(amplitude=-2e-6, t0=0.5, initial=1e-6)
    t = np.array([-1.0, 0.4999, 0.5, 0.6, 10.0])
    r, rd, rdd = ref.evaluate(t)
    # exact arithmetic: initial before, initial + amplitude from t0 on (right-continuous)
    np.testing.assert_array_equal(r, [1e-6, 1e-6, 1e-6 - 2e-6, 1e-6 - 2e-6, 1e-6 - 2e-6])
    np.testing.assert_array_equal(rd, np.zeros(5))
    np.testing.assert_array_equal(rdd, np.zeros(5))
    np.testing.assert_array_equal(ref(t), r)


def test_shaped_step_closed_form_and_c2() -> None:
    """rise_time > 0: the quintic 10τ³ − 15τ⁴ + 6τ⁵ written out here, independently; C2 at
    both ends (value, slope and curvature continuous), the step reached at t0 + rise_time."""
    a, t0, tr, x0 = 2e-6, 0.1, 0.02, -1e-6
    ref = Step(a, t0=t0, initial=x0, rise_time=tr)
    t = np.linspace(0.0, 0.2, 2001)
    r, rd, rdd = ref.evaluate(t)
    tau = np.clip((t - t0) / tr, 0.0, 1.0)
    s = 10 * tau**3 - 15 * tau**4 + 6 * tau**5
    ds = 30 * tau**2 - 60 * tau**3 + 30 * tau**4
    dds = 60 * tau - 180 * tau**2 + 120 * tau**3
    # rounding only: a few ulp of the largest term of each polynomial (|coefficients| <= 360)
    np.testing.assert_allclose(r, x0 + a * s, rtol=0, atol=1e3 * EPS * abs(a))
    np.testing.assert_allclose(rd, a * ds / tr, rtol=0, atol=1e3 * EPS * abs(a) / tr)
    np.testing.assert_allclose(rdd, a * dds / tr**2, rtol=0, atol=1e3 * EPS * abs(a) / tr**2)
    # C2 at the ends: velocity and acceleration vanish before t0 and after t0 + rise_time
    assert np.all(rd[t <= t0] == 0) and np.all(rdd[t <= t0] == 0)
    assert np.all(rd[t >= t0 + tr] == 0) and np.all(rdd[t >= t0 + tr] == 0)
    assert r[-1] == x0 + a
    # peak velocity 15/8 a / rise_time (s' max at τ = 1/2); grid hits τ = 1/2 exactly
    assert float(np.max(rd)) == pytest.approx(15 / 8 * a / tr, rel=1e-12)


def test_shaped_step_rise_time_zero_is_the_ideal_step_and_validated() -> None:
    t = np.linspace(-1.0, 1.0, 101)
    for got, want in zip(Step(1e-6, t0=0.2, rise_time=0.0).evaluate(t),
                         Step(1e-6, t0=0.2).evaluate(t), strict=True):
        np.testing.assert_array_equal(got, want)
    with pytest.raises(ValueError, match=r"rise_time.*>= 0"):
        Step(1e-6, rise_time=-0.01)
    with pytest.raises(ValueError, match=r"Step\.rise_time.*finite"):
        Step(1e-6, rise_time=math.nan)
    ref = reference_from_dict({"kind": "step", "amplitude": 1e-6, "rise_time": 0.01})
    assert isinstance(ref, Step) and ref.rise_time == 0.01
    assert Step.from_dict(ref.to_dict()) == ref


# --------------------------------------------------------------------------------------------
# Sine
# --------------------------------------------------------------------------------------------
def test_sine_paper_command_peak_and_period() -> None:
    # "1 um, 2 Hz": in mode "sine" the amplitude is the zero-to-peak value.
    ref = Sine(amplitude=1e-6, frequency_hz=2.0)
    quarter = 1.0 / (4 * 2.0)
    r, rd, rdd = ref.evaluate(np.array([0.0, quarter, 2 * quarter, 3 * quarter, 4 * quarter]))
    # sin at multiples of pi/2: exact up to a few ulp of 1e-6 (rounding of 2*pi*f*t)
    np.testing.assert_allclose(r, [0.0, 1e-6, 0.0, -1e-6, 0.0], rtol=0, atol=1e-21)
    w = 2 * math.pi * 2.0
    assert rd[0] == pytest.approx(1e-6 * w, rel=1e-15)  # cos(0) = 1 exactly
    assert rdd[1] == pytest.approx(-1e-6 * w * w, rel=1e-12)  # -A w^2 sin(pi/2)
    dense = ref(np.linspace(0, 0.5, 20001))
    # grid contains the peak instants, so the sampled extremes are the true ones (rounding)
    assert dense.max() == pytest.approx(1e-6, rel=1e-12)
    assert dense.min() == pytest.approx(-1e-6, rel=1e-12)


def test_one_minus_cos_starts_from_rest_with_peak_to_peak_amplitude() -> None:
    A, f, off, t0 = 1e-6, 2.0, 3e-6, 0.25
    ref = Sine(A, f, t0=t0, offset=off, mode="one_minus_cos")
    r, rd, rdd = ref.evaluate(np.array([t0 - 0.1, t0, t0 + 1 / (2 * f), t0 + 1 / f]))
    assert r[0] == off and rd[0] == 0.0 and rdd[0] == 0.0  # off before t0 (exact)
    assert r[1] == off and rd[1] == 0.0  # starts from rest at the offset (cos 0 = 1, sin 0 = 0)
    w = 2 * math.pi * f
    assert rdd[1] == pytest.approx(A * w * w / 2, rel=1e-15)  # documented acceleration jump
    assert r[2] == pytest.approx(off + A, rel=1e-15)  # half a period later: peak = off + A
    assert r[3] == pytest.approx(off, abs=1e-21)  # one period later: back at the offset
    dense = ref(np.linspace(t0, t0 + 2 / f, 40001))
    # the peak-to-peak excursion equals the amplitude (grid hits the extremes exactly)
    assert dense.max() - dense.min() == pytest.approx(A, rel=1e-12)


def test_sine_phase_and_offset_and_before_t0() -> None:
    A, f, phase, off, t0 = 2e-6, 5.0, 0.7, -1e-6, 1.0
    ref = Sine(A, f, t0=t0, offset=off, phase=phase)
    r, rd, rdd = ref.evaluate(np.array([0.0, 0.999, t0]))
    np.testing.assert_array_equal(r[:2], [off, off])  # oscillating term is zero before t0
    np.testing.assert_array_equal(rd[:2], [0.0, 0.0])
    np.testing.assert_array_equal(rdd[:2], [0.0, 0.0])
    # at t0: theta = phase exactly, so only the rounding of sin/cos (~1 ulp) remains
    assert r[2] == pytest.approx(off + A * math.sin(phase), rel=1e-15)
    assert rd[2] == pytest.approx(A * 2 * math.pi * f * math.cos(phase), rel=1e-15)


@pytest.mark.parametrize("mode", ["sine", "one_minus_cos"])
def test_sine_derivatives_match_finite_differences(mode: SineMode) -> None:
    A, f, off, t0, phase = 1e-6, 2.0, 2e-6, 0.1, 0.3
    ref = Sine(A, f, t0=t0, offset=off, phase=phase, mode=mode)
    w = 2 * math.pi * f
    h = 1e-5
    t = np.linspace(t0 + 2 * h, t0 + 1.3, 997)  # stay clear of the switch-on at t0
    r, rd, rdd = ref.evaluate(t)
    # d3/dt3 and d4/dt4 of A sin / (A/2)(1 - cos) are bounded by |A| w^3 and |A| w^4
    tol_v = fd_tolerance(h, abs(A) * w**3, abs(off) + abs(A), abs(A) * w, t[-1] + h)
    tol_a = fd_tolerance(h, abs(A) * w**4, abs(A) * w, abs(A) * w * w, t[-1] + h)
    assert np.max(np.abs(central_difference(ref, t, h) - rd)) <= tol_v
    assert np.max(np.abs(central_difference(velocity(ref), t, h) - rdd)) <= tol_a
    # the tolerances are far below the signal: a wrong factor would be caught
    assert tol_v < 1e-6 * A * w and tol_a < 1e-6 * A * w * w


# --------------------------------------------------------------------------------------------
# SCurve
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("order", [5, 7])
def test_scurve_boundary_conditions_and_midpoint(order: SCurveOrder) -> None:
    A, T, t0, x0 = -3e-6, 0.2, 0.5, 1e-6
    ref = SCurve(A, T, t0=t0, initial=x0, order=order)
    r, rd, rdd = ref.evaluate(np.array([t0 - 1.0, t0, t0 + T / 2, t0 + T, t0 + T + 1.0]))
    assert r[0] == x0 and r[1] == x0  # exact: s(0) = 0
    assert r[3] == pytest.approx(x0 + A, rel=1e-15) and r[4] == pytest.approx(x0 + A, rel=1e-15)
    np.testing.assert_array_equal(rd[[0, 1, 3, 4]], 0.0)  # s'(0) = s'(1) = 0 exactly
    np.testing.assert_array_equal(rdd[[0, 1, 3, 4]], 0.0)  # s''(0) = s''(1) = 0 exactly
    # symmetry s(1/2) = 1/2; peak velocity s'(1/2) = 15/8 (quintic) or 35/16 (septic)
    assert r[2] == pytest.approx(x0 + A / 2, rel=1e-14)
    peak = {5: 15 / 8, 7: 35 / 16}[order]
    assert rd[2] == pytest.approx(peak * A / T, rel=1e-14)
    assert rdd[2] == pytest.approx(0.0, abs=1e-12 * abs(A) / T**2)  # inflection at midpoint


def test_quintic_peak_acceleration_closed_form() -> None:
    A, T = 1e-6, 0.1
    ref = SCurve(A, T)
    # s'' = 60x - 180x^2 + 120x^3 is maximal at x = (3 - sqrt(3)) / 6 with value 10/sqrt(3)
    x_star = (3 - math.sqrt(3)) / 6
    assert ref.evaluate(x_star * T)[2] == pytest.approx(10 / math.sqrt(3) * A / T**2, rel=1e-13)


@pytest.mark.parametrize("order", [5, 7])
def test_scurve_derivatives_match_finite_differences(order: SCurveOrder) -> None:
    A, T, t0, x0 = 2e-6, 0.05, 0.01, -1e-6
    ref = SCurve(A, T, t0=t0, initial=x0, order=order)
    h = 1e-7
    # inside the move, clear of its ends (the jerk of the quintic jumps there), plus outside
    t = np.concatenate([np.linspace(t0 + 2 * h, t0 + T - 2 * h, 801), [t0 - 0.1, t0 + T + 0.1]])
    r, rd, rdd = ref.evaluate(t)
    # |s'| <= 35/16 < 3 and |s''| <= 7.6 < 10 on [0, 1] for both orders (septic is larger)
    tol_v = fd_tolerance(
        h, abs(A) * S3_BOUND[order] / T**3, abs(x0) + abs(A), 3.0 * abs(A) / T, t[-1] + h
    )
    tol_a = fd_tolerance(
        h, abs(A) * S4_BOUND[order] / T**4, 3.0 * abs(A) / T, 10.0 * abs(A) / T**2, t[-1] + h
    )
    assert np.max(np.abs(central_difference(ref, t, h) - rd)) <= tol_v
    assert np.max(np.abs(central_difference(velocity(ref), t, h) - rdd)) <= tol_a
    assert tol_v < 1e-4 * abs(A) / T and tol_a < 1e-4 * abs(A) / T**2  # tolerances are tight


@settings(max_examples=50, deadline=None)
@given(
    amplitude=st.floats(1e-9, 1e-2) | st.floats(-1e-2, -1e-9),
    duration=st.floats(1e-3, 10.0),
    order=st.sampled_from([5, 7]),
)
def test_scurve_is_monotone_and_bounded(
    amplitude: float, duration: float, order: SCurveOrder
) -> None:
    ref = SCurve(amplitude, duration, order=order)
    r, rd, _ = ref.evaluate(np.linspace(-0.1 * duration, 1.1 * duration, 2001))
    # s' = 30 x^2 (1-x)^2 >= 0 (quintic), 140 x^3 (1-x)^3 >= 0 (septic): never moves backwards
    assert np.all(np.sign(amplitude) * rd >= 0.0)
    lo, hi = min(0.0, amplitude), max(0.0, amplitude)
    slack = 4 * EPS * abs(amplitude)  # rounding of the polynomial evaluation
    assert np.all(r >= lo - slack) and np.all(r <= hi + slack)


# --------------------------------------------------------------------------------------------
# Sequence
# --------------------------------------------------------------------------------------------
def test_sequence_uses_local_time_and_piecewise_selection() -> None:
    up = SCurve(1e-6, 0.5)
    dwell_then_sine = Sine(0.5e-6, 2.0, t0=0.2, offset=1e-6, mode="one_minus_cos")
    seq = Sequence([(1.0, up), (2.0, dwell_then_sine)])
    t = np.array([0.0, 1.0, 1.25, 1.9, 2.0, 2.1, 2.2 + 0.25, 5.0])
    r, rd, rdd = seq.evaluate(t)
    exp = np.empty_like(t)
    exp_v = np.empty_like(t)
    # first piece also before its start; evaluated at t - 1.0
    for i in range(4):
        exp[i], exp_v[i], _ = up.evaluate(t[i] - 1.0)
    for i in range(4, 8):
        exp[i], exp_v[i], _ = dwell_then_sine.evaluate(t[i] - 2.0)
    np.testing.assert_array_equal(r, exp)
    np.testing.assert_array_equal(rd, exp_v)
    assert r[0] == 0.0 and r[2] == pytest.approx(0.5e-6, rel=1e-14)  # midpoint of the S-curve
    assert r[5] == 1e-6  # dwell: sine not yet on (local t0 = 0.2 s)
    assert r[6] == pytest.approx(1.5e-6, rel=1e-14)  # half a period after 2.2 s: offset + A


def test_sequence_switches_exactly_at_start_times() -> None:
    seq = Sequence([(0.0, Step(1.0)), (1.0, Step(2.0)), (3.0, Step(-1.0))])
    r = seq(np.array([-0.5, 0.0, np.nextafter(1.0, 0.0), 1.0, 2.999, 3.0, 4.0]))
    # local time of piece 0 before 0 s is negative -> its initial value 0
    np.testing.assert_array_equal(r, [0.0, 1.0, 1.0, 2.0, 2.0, -1.0, -1.0])


def test_sequence_of_sequences_and_shapes() -> None:
    inner = Sequence([(0.0, Step(1.0)), (0.5, Step(3.0))])
    outer = Sequence([(0.0, Step(0.0)), (2.0, inner)])
    assert float(outer(2.6)) == 3.0 and float(outer(2.4)) == 1.0 and float(outer(1.0)) == 0.0
    r, rd, rdd = outer.evaluate(2.6)
    assert r.shape == rd.shape == rdd.shape == ()
    r2 = outer(np.zeros((3, 2)))
    assert r2.shape == (3, 2)


@pytest.mark.parametrize(
    "segments, match",
    [
        ([], "at least one"),
        ([(0.0, Step(1.0)), (0.0, Step(2.0))], r"strictly increasing.*segments\[1\]"),
        ([(1.0, Step(1.0)), (0.5, Step(2.0))], "strictly increasing"),
        ([(math.nan, Step(1.0))], r"segments\[0\]\.start.*finite"),
        ([(0.0, "step")], "must be a Reference"),
        ([(0.0,)], "pair"),
    ],
)
def test_sequence_validation(segments, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        Sequence(segments)


# --------------------------------------------------------------------------------------------
# shapes, immutability, validation
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "ref",
    [Step(1.0), Sine(1.0, 1.0), SCurve(1.0, 1.0), Sequence([(0.0, Sine(1.0, 1.0))])],
)
def test_evaluate_shapes(ref: Reference) -> None:
    for t in (0.3, np.float64(0.3), [0.1, 0.2], np.linspace(0, 1, 7)):
        out = ref.evaluate(t)
        assert len(out) == 3
        for arr in out:
            assert isinstance(arr, np.ndarray) and arr.shape == np.shape(t)
            assert arr.dtype == np.float64
        assert ref(t).shape == np.shape(t)
    with pytest.raises(ValueError, match=r"t\[1\]"):
        ref.evaluate([0.0, math.nan])


def test_frozen() -> None:
    ref = Sine(1e-6, 2.0)
    with pytest.raises(dataclasses.FrozenInstanceError):
        ref.amplitude = 2e-6  # type: ignore[misc]


@pytest.mark.parametrize(
    "factory, match",
    [
        (lambda: Step(math.nan), r"Step\.amplitude.*finite.*m"),
        (lambda: Step(1.0, t0=math.inf), r"Step\.t0.*finite.*s"),
        (lambda: Step(True), r"Step\.amplitude.*real number"),  # type: ignore[arg-type]
        (lambda: Sine(1.0, 0.0), r"Sine\.frequency_hz.*> 0 Hz.*0\.0"),
        (lambda: Sine(1.0, -2.0), r"Sine\.frequency_hz.*> 0 Hz"),
        (lambda: Sine(math.inf, 2.0), r"Sine\.amplitude.*finite"),
        (lambda: Sine(1.0, 2.0, phase=math.nan), r"Sine\.phase.*rad"),
        (lambda: Sine(1.0, 2.0, mode="cosine"), r"Sine\.mode.*'cosine'"),  # type: ignore[arg-type]
        (lambda: SCurve(1.0, 0.0), r"SCurve\.duration.*> 0 s"),
        (lambda: SCurve(1.0, -1.0), r"SCurve\.duration.*> 0 s"),
        (lambda: SCurve(1.0, 1.0, initial=math.nan), r"SCurve\.initial.*finite.*m"),
        (lambda: SCurve(1.0, 1.0, order=6), r"SCurve\.order.*6"),  # type: ignore[arg-type]
    ],
)
def test_constructor_validation(factory, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        factory()


def test_integer_inputs_are_stored_as_float() -> None:
    ref = SCurve(1, 2)  # type: ignore[arg-type]
    assert isinstance(ref.amplitude, float) and isinstance(ref.duration, float)
    assert ref.to_dict()["amplitude"] == 1.0


# --------------------------------------------------------------------------------------------
# serialisation
# --------------------------------------------------------------------------------------------
EXAMPLES: list[Reference] = [
    Step(1e-6, t0=0.1, initial=-1e-6),
    Sine(1e-6, 2.0),
    Sine(1e-6, 2.0, t0=0.5, offset=1e-7, phase=0.2, mode="one_minus_cos"),
    SCurve(5e-6, 0.3, t0=0.2, initial=1e-6, order=7),
    Sequence(
        [
            (0.0, SCurve(1e-6, 0.2)),
            (1.0, Sine(1e-6, 2.0, offset=1e-6, mode="one_minus_cos")),
            (3.0, Sequence([(0.0, Step(0.0, initial=1e-6))])),
        ]
    ),
]


@pytest.mark.parametrize("ref", EXAMPLES, ids=lambda r: r.kind)
def test_dict_json_round_trip(ref: Reference) -> None:
    d = ref.to_dict()
    assert d["kind"] == ref.kind
    back = reference_from_dict(json.loads(json.dumps(d)))
    assert back == ref and type(back) is type(ref)
    assert Reference.from_dict(d) == ref
    assert type(ref).from_dict(d) == ref
    t = np.linspace(-0.5, 4.0, 301)
    for a, b in zip(ref.evaluate(t), back.evaluate(t), strict=True):
        np.testing.assert_array_equal(a, b)


def test_toml_study_config() -> None:
    tomllib = pytest.importorskip("tomllib")
    cfg = tomllib.loads(
        """
        [reference]
        kind = "sequence"

        [[reference.segments]]
        start = 0.0
        reference = { kind = "scurve", amplitude = 1e-6, duration = 0.5 }

        [[reference.segments]]
        start = 1.0
        reference = { kind = "sine", amplitude = 1e-6, frequency_hz = 2, mode = "one_minus_cos" }
        """
    )
    ref = reference_from_dict(cfg["reference"])
    assert ref == Sequence([(0.0, SCurve(1e-6, 0.5)), (1.0, Sine(1e-6, 2.0, mode="one_minus_cos"))])


def test_subclass_from_dict_without_kind_and_pair_segments() -> None:
    assert Sine.from_dict({"amplitude": 1e-6, "frequency_hz": 2.0}) == Sine(1e-6, 2.0)
    seq = reference_from_dict(
        {"kind": "sequence", "segments": [[0.0, {"kind": "step", "amplitude": 1.0}]]}
    )
    assert seq == Sequence([(0.0, Step(1.0))])


@pytest.mark.parametrize(
    "d, match",
    [
        ({"amplitude": 1.0}, "'kind'"),
        ({"kind": "ramp", "amplitude": 1.0}, "unknown reference kind 'ramp'"),
        ({"kind": "sine", "amplitude": 1.0, "frequency": 2.0}, r"unknown key.*'frequency'"),
        ({"kind": "sine", "amplitude": 1.0}, r"missing.*'frequency_hz'"),
        ({"kind": "scurve", "amplitude": "1e-6", "duration": 1.0}, r"SCurve\.amplitude"),
        ({"kind": "sequence", "segments": "abc"}, "list of pieces"),
        ({"kind": "sequence", "segments": [{"start": 0.0}]}, r"missing \['reference'\]"),
        (
            {"kind": "sequence", "segments": [{"start": 0, "ref": {}, "reference": {}}]},
            r"unknown \['ref'\]",
        ),
        ({"kind": "sequence", "segments": [[0.0, 5]]}, "must be a mapping"),
        ({"kind": "sequence", "segments": []}, "at least one"),
    ],
)
def test_from_dict_errors(d, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        reference_from_dict(d)


def test_subclass_from_dict_kind_mismatch() -> None:
    with pytest.raises(ValueError, match="builds a Sine"):
        Step.from_dict({"kind": "sine", "amplitude": 1.0, "frequency_hz": 1.0})


finite = st.floats(-1e3, 1e3, allow_nan=False)


@st.composite
def references(draw, depth: int = 0) -> Reference:
    options = ["step", "sine", "scurve"] + (["sequence"] if depth < 2 else [])
    kind = draw(st.sampled_from(options))
    if kind == "step":
        return Step(draw(finite), t0=draw(finite), initial=draw(finite))
    if kind == "sine":
        return Sine(
            draw(finite),
            draw(st.floats(1e-3, 1e4)),
            t0=draw(finite),
            offset=draw(finite),
            phase=draw(st.floats(-10, 10)),
            mode=draw(st.sampled_from(["sine", "one_minus_cos"])),
        )
    if kind == "scurve":
        return SCurve(
            draw(finite),
            draw(st.floats(1e-6, 1e3)),
            t0=draw(finite),
            initial=draw(finite),
            order=draw(st.sampled_from([5, 7])),
        )
    starts = draw(st.lists(finite, min_size=1, max_size=4, unique=True))
    return Sequence([(s, draw(references(depth + 1))) for s in sorted(starts)])


@settings(max_examples=100, deadline=None)
@given(ref=references())
def test_round_trip_property(ref: Reference) -> None:
    back = reference_from_dict(json.loads(json.dumps(ref.to_dict())))
    assert back == ref
    assert back.to_dict() == ref.to_dict()
