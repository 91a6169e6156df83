"""The per-run shortcuts of :meth:`ClosedLoop.run` never serve stale or unchecked samples.

The engine keeps the checked samples of the last *immutable* reference
(:func:`~smcdesign.sim.references.is_immutable`) for the next run of the same object; a
mutable reference object is evaluated and checked on every run, and a changed
``reference_bound`` re-checks a kept one. References: the closed forms of the waveforms.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from smcdesign import rig
from smcdesign.sim import ClosedLoop
from smcdesign.sim.references import SCurve, Sequence, Sine, Step, is_immutable

N = 40  # samples per run: the shortcuts do not depend on the length


@pytest.fixture(scope="module")
def loop() -> ClosedLoop:
    tb = rig.Testbed.load()
    return ClosedLoop(tb.true_plant(), tb.smc(), tb.instruments, jit=False)


class MutableSine:
    """A user reference whose amplitude [m] can change between runs."""

    def __init__(self, amplitude: float, frequency_hz: float):
        self.amplitude, self.frequency_hz = amplitude, frequency_hz

    def evaluate(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        w = 2.0 * math.pi * self.frequency_hz
        a = self.amplitude
        return a * np.sin(w * t), a * w * np.cos(w * t), -a * w * w * np.sin(w * t)


def test_a_mutable_reference_is_evaluated_on_every_run(loop):
    ref = MutableSine(1e-6, 2.0)
    tk = loop.T * np.arange(N)
    r1 = loop.run(reference=ref, n_steps=N).signals["r"]
    ref.amplitude = 3e-6
    r2 = loop.run(reference=ref, n_steps=N).signals["r"]
    # closed form of each amplitude; rtol 1e-15: one product and one sine in float64
    np.testing.assert_allclose(r1, 1e-6 * np.sin(2 * math.pi * 2.0 * tk), rtol=1e-15, atol=0)
    np.testing.assert_allclose(r2, 3e-6 * np.sin(2 * math.pi * 2.0 * tk), rtol=1e-15, atol=0)
    ref.amplitude = math.nan  # and it is checked again
    with pytest.raises(ValueError, match="reference is not finite at sample 0 .*: r = nan"):
        loop.run(reference=ref, n_steps=N)


def test_a_kept_reference_is_rechecked_against_a_changed_bound(loop):
    ref = Sine(2.0, 2.0)  # 2 m: within the default bound of 1000 m
    first = loop.run(reference=ref, n_steps=N).signals["r"]
    again = loop.run(reference=ref, n_steps=N).signals["r"]
    assert first.tobytes() == again.tobytes() and first is not again
    tk = loop.T * np.arange(N)
    # closed form; rtol 1e-15: one product and one sine in float64
    np.testing.assert_allclose(first, 2.0 * np.sin(2 * math.pi * 2.0 * tk), rtol=1e-15)
    old = loop.reference_bound
    try:
        loop.reference_bound = 0.1
        with pytest.raises(ValueError, match=r"beyond ±0\.1 m \(reference_bound\)"):
            loop.run(reference=ref, n_steps=N)
    finally:
        loop.reference_bound = old
    # a different length is evaluated anew
    assert loop.run(reference=ref, n_steps=N + 5).signals["r"].size == N + 5


def test_which_references_are_immutable():
    class MySine(Sine):
        pass

    assert is_immutable(Sine(1e-6, 2.0)) and is_immutable(Step(1e-6))
    assert is_immutable(SCurve(1e-6, 0.1))
    assert is_immutable(Sequence([(0.0, Step(1e-6)), (0.1, Sine(1e-6, 2.0))]))
    assert not is_immutable(MySine(1e-6, 2.0))
    assert not is_immutable(Sequence([(0.0, Step(1e-6)), (0.1, MySine(1e-6, 2.0))]))
    assert not is_immutable(MutableSine(1e-6, 2.0))
    assert not is_immutable(None)
