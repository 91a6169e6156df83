"""Virtual identification experiments on a known plant (for testing and the testbed).

Each function takes the *true* plant (any :class:`smcdesign.plants.PlantModel`), the sample
time and an :class:`Instrument`, and returns :class:`~smcdesign.identification.data.MeasuredData`
in SI units in the friction coordinates of the plant (the drive coordinate: screw angle
[rad], screw speed [rad/s], motor torque [N·m] for a ball screw; position [m], velocity
[m/s], force [N] for a linear motor). The position is *measured* the way the rig does it:
the plant's measured position [m] (the slide, by a laser interferometer, or a linear
encoder) with additive noise, quantized to the resolution, divided by the plant's
``transmission`` to give the drive coordinate.

Every experiment runs on the one closed-loop engine, :class:`smcdesign.sim.ClosedLoop` (its
substep and refinement policy, :mod:`smcdesign.sim.integrators`; one compiled ``mapaccum``
over the samples), with the instrument mapped onto :class:`smcdesign.sim.Instruments`
(quantization, noise, computation delay, DAC limit). The experimenter's loops are
:class:`~smcdesign.controllers.base.DiscreteController` subclasses commanding volts; the
drive turns them into torque/force with the *true* plant's ``actuator_gain``, and the
recorded torque/force is what the drive's current sensor reports: the applied value, plus
the instrument's ``torque_noise_std``.

Experiments:

(a) :func:`constant_velocity_sweep` — velocity-controlled runs at a list of velocities under a
    PI controller (:class:`VelocityPI`) on the first-difference velocity of the quantized
    position; the mean torque once settled against the mean measured velocity is the
    friction-velocity map (paper Fig. 2).
(b) :func:`presliding_experiment` — small open-loop torque steps and a ramp below
    breakaway (:class:`CommandSchedule`): presliding responses (paper Fig. 3), for the
    dynamic fit.
(c) :func:`closed_loop_trajectory` — PD position control (:class:`PositionPD`) tracking a
    multi-sine (or any given reference), recording position and torque, for the drive fit.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from smcdesign._core.validate import integer_choice, nonnegative, positive
from smcdesign.controllers.base import DiscreteController
from smcdesign.errors import NonFiniteStateError
from smcdesign.identification.data import MeasuredData
from smcdesign.plants.base import PlantModel
from smcdesign.rig.drive_controllers import CommandSchedule, PositionPD, VelocityPI
from smcdesign.sim.closedloop import ClosedLoop, Instruments
from smcdesign.sim.integrators import check_substeps, default_substeps
from smcdesign.sim.results import SimResult

__all__ = [
    "Instrument",
    "HENE_LAMBDA_512",
    "VelocityPI",
    "PositionPD",
    "CommandSchedule",
    "sweep_velocities",
    "constant_velocity_sweep",
    "presliding_experiment",
    "closed_loop_trajectory",
    "output_filters",
]

FloatArray = NDArray[np.float64]

#: Resolution of a HeNe laser interferometer with ×512 interpolation: 632.8 nm / 512 [m].
HENE_LAMBDA_512 = 632.8e-9 / 512


@dataclass(frozen=True)
class Instrument:
    """Measurement chain of the virtual rig: :class:`~smcdesign.sim.Instruments` plus the
    noise of the torque/force record.

    Parameters
    ----------
    quantization : float
        Resolution of the position sensor [m]; 0 disables quantization. Default
        632.8 nm / 512 ≈ 1.236 nm (HeNe laser, ×512 interpolation).
    noise_std : float
        Standard deviation of additive white noise on the measured position before
        quantization [m] (air turbulence, electronics, vibration). Default 1 nm.
    torque_noise_std : float
        Standard deviation of additive white noise on the *recorded* torque/force [N·m or N]
        (the drive's current sensor); the plant receives the applied value. Default 0.
    seed : int or None
        Seed of the noise generators (``None``: fresh entropy).
    delay : int
        Computation delay of the experimenter's controller in samples (0 or 1). Default 0:
        the command computed from the sample at t_k is applied from t_k.
    u_max : float, optional
        DAC limit [V] (default: the plant's ``u_max``).
    """

    quantization: float = HENE_LAMBDA_512
    noise_std: float = 1e-9
    torque_noise_std: float = 0.0
    seed: int | None = 0
    delay: int = 0
    u_max: float | None = None

    def __post_init__(self) -> None:
        nonnegative("quantization", self.quantization, "m")
        nonnegative("noise_std", self.noise_std, "m")
        nonnegative("torque_noise_std", self.torque_noise_std, "N·m")
        seed = self.seed
        if seed is not None and (not isinstance(seed, numbers.Integral)
                                 or isinstance(seed, (bool, np.bool_))):
            raise ValueError(f"seed must be an integer or None, got {self.seed!r}")
        integer_choice("delay", self.delay, (0, 1))
        if self.u_max is not None:
            positive("u_max", self.u_max, "V")

    def rng(self) -> np.random.Generator:
        """A fresh generator from :attr:`seed`."""
        return np.random.default_rng(self.seed)

    def instruments(self, plant: PlantModel) -> Instruments:
        """The engine's :class:`~smcdesign.sim.Instruments` of this chain on ``plant``.

        The position noise of a run is ``default_rng(seed).normal(0, noise_std, N)``, the
        stream :meth:`rng` gives; with ``seed=None`` a fresh seed is drawn here.
        """
        entropy = np.random.SeedSequence().entropy
        seed = self.seed if self.seed is not None else int(entropy)  # type: ignore[arg-type]
        return Instruments(
            quantization=float(self.quantization),
            noise_std=float(self.noise_std),
            delay=int(self.delay),
            u_max=float(plant.u_max if self.u_max is None else self.u_max),
            seed=int(seed),
        )

    def measure(self, position: Any, noise: Any) -> Any:
        """Quantized noisy reading [m] of ``position`` [m] (numeric or CasADi).

        The reading rule of :class:`~smcdesign.sim.ClosedLoop`, ``q·floor((x + n)/q + ½)``,
        for post-processing and checks; the experiments measure through the engine.
        """
        y = position + noise
        q = self.quantization
        if q == 0:
            return y
        if isinstance(y, (ca.SX, ca.MX)):
            return q * ca.floor(y / q + 0.5)
        return q * np.floor(np.asarray(y) / q + 0.5)


def _check_common(plant: PlantModel, T: float, instrument: Instrument) -> None:
    if not isinstance(plant, PlantModel):
        raise TypeError(f"plant must be a PlantModel, got {type(plant).__name__}")
    positive("T", T, "s")
    if not isinstance(instrument, Instrument):
        raise TypeError(f"instrument must be an Instrument, got {type(instrument).__name__}")


def _drive_inertia(plant: PlantModel) -> float:
    """Inertia seen by the drive at low frequency [kg·m² or kg]."""
    return plant.rigid_inertia


def output_filters(plant: PlantModel, T: float, lowpass_hz: float | None) -> list[FloatArray]:
    """Biquads (rows ``[b0, b1, b2, a1, a2]``) shaping the controller output.

    For a plant with structural modes (the two-mass model: slide flexure ≈ 126 Hz, nut
    ≈ 1.9 kHz, lightly damped and *non-collocated* with the slide interferometer) a notch
    (Q = 1) is placed at every mode below the Nyquist frequency, as an experimenter would
    after measuring a frequency response; otherwise the loops of this module are unstable.
    ``lowpass_hz`` adds a 2nd-order Butterworth low-pass.
    """
    from scipy.signal import butter, iirnotch

    fs = 1.0 / T
    out = []
    for f0 in plant.modes().frequency_hz:  # none for a rigid plant
        if 0 < f0 < 0.45 * fs:
            b, a = iirnotch(float(f0), 1.0, fs=fs)
            out.append(np.array([b[0], b[1], b[2], a[1], a[2]]) / a[0])
    if lowpass_hz is not None and lowpass_hz < 0.45 * fs:
        b, a = butter(2, lowpass_hz, fs=fs)
        out.append(np.array([b[0], b[1], b[2], a[1], a[2]]) / a[0])
    return out


# ---- the experimenter's controllers -------------------------------------------------------
class _Samples:
    """Sampled reference ``(r, ṙ, r̈)`` of the measured position [m, m/s, m/s²], one value
    per sample, in the form :meth:`ClosedLoop.run` takes."""

    def __init__(self, r: FloatArray, rd: FloatArray, rdd: FloatArray | None = None) -> None:
        self.r, self.rd = r, rd
        self.rdd = np.zeros_like(r) if rdd is None else rdd

    def evaluate(self, t: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        n = np.size(t)
        if n != self.r.size:
            raise ValueError(f"sampled reference has {self.r.size} samples, run needs {n}")
        return self.r, self.rd, self.rdd


def _substeps(plant: PlantModel, T: float, substeps: int | None, max_speed: float) -> int:
    """Base substeps: given, or the rule of :func:`default_substeps` for the speeds this
    experiment reaches (``max_speed`` [drive units/s], with margin) rather than the actuator
    limit, which usually allows far fewer substeps."""
    if substeps is None:
        return default_substeps(plant, T, max_speed=max_speed)
    if (not isinstance(substeps, numbers.Integral) or isinstance(substeps, (bool, np.bool_))
            or substeps < 1):
        raise ValueError(f"substeps must be an integer >= 1, got {substeps!r}")
    return int(substeps)


def _run(plant: PlantModel, controller: DiscreteController, instrument: Instrument,
         n: int, substeps: int, reference: _Samples | None, hint: str) -> SimResult:
    """``n`` samples of ``controller`` on ``plant`` through ``instrument`` (one ClosedLoop
    run); the bristle-mode stability of the substep is checked on the result."""
    loop = ClosedLoop(plant, controller, instrument.instruments(plant), substeps)
    try:
        res = loop.run(n_steps=n, reference=reference)
    except NonFiniteStateError as exc:
        raise NonFiniteStateError(f"the virtual experiment diverged: {exc}; {hint}") from None
    check_substeps(plant, loop.T, substeps, res.x[:, plant.drive_velocity], stacklevel=4)
    return res


def _record_torque(u: FloatArray, instrument: Instrument, offset: int) -> FloatArray:
    """What the drive's current sensor reports: the applied torque ``u`` plus white noise of
    ``torque_noise_std`` (a stream of its own per experiment ``offset``)."""
    if instrument.torque_noise_std == 0:
        return u
    # a different stream than the position noise (same seed, shifted)
    seed = None if instrument.seed is None else instrument.seed + 7919 * (offset + 1)
    return u + np.random.default_rng(seed).normal(0.0, instrument.torque_noise_std, u.size)


_UNSTABLE = "the closed loop is unstable for this plant; lower bandwidth_hz or add lowpass_hz"


def sweep_velocities(v_min: float, v_max: float, n_per_side: int) -> FloatArray:
    """Log-spaced test velocities ``+v_min … +v_max`` then ``−v_min … −v_max`` [rad/s]."""
    positive("v_min", v_min, "rad/s")
    positive("v_max", v_max, "rad/s")
    if v_max < v_min:
        raise ValueError(f"v_max must be >= v_min, got {v_max!r} < {v_min!r}")
    if not isinstance(n_per_side, int) or n_per_side < 1:
        raise ValueError(f"n_per_side must be an integer >= 1, got {n_per_side!r}")
    v = np.geomspace(v_min, v_max, n_per_side)
    return np.concatenate([v, -v])


def constant_velocity_sweep(
    plant: PlantModel,
    T: float,
    instrument: Instrument,
    velocities: ArrayLike,
    *,
    bandwidth_hz: float = 100.0,
    settle_travel: float = 20e-6,
    settle_time: float = 0.1,
    average_travel: float = 10e-6,
    average_time: float = 0.2,
    lowpass_hz: float | None = None,
    substeps: int | None = None,
) -> MeasuredData:
    """Friction-velocity map by velocity-controlled constant-speed runs (paper Fig. 2).

    The runs follow each other in the order of ``velocities`` (as on a rig), in one
    :class:`~smcdesign.sim.ClosedLoop` run. Velocity is the first difference of the
    quantized drive position; a PI controller (:class:`VelocityPI`)
    ``u = Kp e + Ki ∫e`` with ``Kp = J ωc``, ``Ki = Kp ωc / 4`` (ωc = 2π·``bandwidth_hz``,
    J the plant's rigid-body inertia) holds each reference, commanding ``u / actuator_gain``
    volts. Each run first settles for ``max(settle_time, settle_travel / |v_meas|)``
    (v_meas = v · transmission, the speed of the measured body) and is then averaged over
    ``max(average_time, average_travel / |v_meas|)``: the bristle transient scales with
    travel, not time, so slow runs settle longer.

    Parameters
    ----------
    plant : PlantModel
        True plant.
    T : float
        Sample time [s].
    instrument : Instrument
        Position measurement, delay, DAC limit and torque-record noise.
    velocities : array_like
        Drive-speed references [rad/s or m/s], non-zero.
    bandwidth_hz : float
        Velocity-loop crossover [Hz].
    settle_travel, average_travel : float
        Travel of the measured body [m] to discard / to average over.
    settle_time, average_time : float
        Minimum durations [s].
    lowpass_hz : float, optional
        2nd-order low-pass on the command [Hz]; structural modes of a plant with modes are
        notched automatically (:func:`output_filters`).
    substeps : int, optional
        Base RK4 substeps per sample (default: :func:`smcdesign.sim.default_substeps` at
        twice the largest reference speed).

    Returns
    -------
    MeasuredData
        One row per run: ``velocity`` (mean measured speed over the window [rad/s]),
        ``force`` (mean recorded torque [N·m]), ``velocity_ref`` [rad/s], ``force_std`` (std
        of the torque samples in the window [N·m]) and ``duration`` (window length [s]).
        (Drive units: m/s and N for a linear motor.)
    """
    _check_common(plant, T, instrument)
    vel = np.asarray(velocities, dtype=float).ravel()
    if vel.size == 0 or not np.all(np.isfinite(vel)) or np.any(vel == 0):
        raise ValueError("velocities must be a non-empty list of finite non-zero speeds [rad/s]")
    for name, val, unit in (
        ("bandwidth_hz", bandwidth_hz, "Hz"),
        ("settle_travel", settle_travel, "m"),
        ("average_travel", average_travel, "m"),
        ("average_time", average_time, "s"),
    ):
        positive(name, val, unit)
    nonnegative("settle_time", settle_time, "s")
    n_sub = _substeps(plant, T, substeps, 2.0 * float(np.max(np.abs(vel))))
    lead = plant.transmission
    J = _drive_inertia(plant)
    wc = 2 * math.pi * bandwidth_hz
    kp = J * wc
    ki = kp * wc / 4.0
    refs, windows = [], []
    n0 = 0
    for v in vel:
        v_meas = abs(v) * lead
        ns = max(1, int(math.ceil(max(settle_time, settle_travel / v_meas) / T)))
        na = max(2, int(math.ceil(max(average_time, average_travel / v_meas) / T)))
        refs.append(np.full(ns + na, v))
        windows.append((n0 + ns, n0 + ns + na))
        n0 += ns + na
    w_ref = np.concatenate(refs)
    # reference of the measured position: speed w_ref·lead, position its running integral
    rd = w_ref * lead
    r = np.concatenate([[0.0], np.cumsum(rd[:-1]) * T])
    ctrl = VelocityPI(T, kp, ki, transmission=lead, actuator_gain=plant.actuator_gain,
                      filters=output_filters(plant, T, lowpass_hz))
    res = _run(plant, ctrl, instrument, w_ref.size, n_sub, _Samples(r, rd), _UNSTABLE)
    theta_m = res.signals["y"] / lead
    u_rec = _record_torque(res.u, instrument, 0)
    rows: dict[str, list[float]] = {k: [] for k in
                                    ("velocity", "force", "velocity_ref", "force_std", "duration")}
    for v, (a, b) in zip(vel, windows, strict=True):
        dur = (b - a) * T
        # mean speed from the position difference over the window (θm_k measured at t_k)
        rows["velocity"].append(float(theta_m[b - 1] - theta_m[a - 1]) / dur)
        rows["force"].append(float(np.mean(u_rec[a:b])))
        rows["velocity_ref"].append(float(v))
        rows["force_std"].append(float(np.std(u_rec[a:b])))
        rows["duration"].append(dur)
    return MeasuredData({k: np.asarray(x) for k, x in rows.items()}, source="<sweep>")


def presliding_experiment(
    plant: PlantModel,
    T: float,
    instrument: Instrument,
    *,
    amplitude: float | None = None,
    levels: ArrayLike | None = None,
    hold: float = 0.1,
    ramp_time: float = 0.6,
    substeps: int | None = None,
) -> MeasuredData:
    """Open-loop torque steps and a triangular ramp below breakaway (paper Fig. 3).

    The torque schedule is commanded in volts (``/ actuator_gain``) by a
    :class:`CommandSchedule` on :class:`~smcdesign.sim.ClosedLoop`, so the position is
    measured by the same instrument model as in the closed-loop experiments.

    Parameters
    ----------
    plant : PlantModel
        True plant, starting at rest with its friction unloaded.
    T : float
        Sample time [s].
    instrument : Instrument
        Position measurement; ``torque_noise_std`` is added to the recorded torque.
    amplitude : float, optional
        Largest torque [N·m] (force [N]). Default: half the smaller breakaway level of the
        plant's friction (an experimenter sets it below the breakaway torque measured
        beforehand).
    levels : array_like, optional
        Step levels as fractions of ``amplitude``, each held ``hold`` seconds. Default
        ``0, .5, 1, .5, 0, -.5, -1, -.5, 0``.
    hold : float
        Duration of each level [s].
    ramp_time : float
        Duration of the final triangle 0 → +A → −A → 0 [s] (0: no ramp); followed by a rest
        of ``hold``.
    substeps : int, optional
        Base RK4 substeps per sample (default: :func:`smcdesign.sim.default_substeps` at ten
        times the largest Stribeck velocity: below breakaway the speed stays small).

    Returns
    -------
    MeasuredData
        ``time`` [s], ``input`` (recorded torque [N·m], held over each sample), ``position``
        (measured drive position [rad]) and ``true_position`` [rad] (m and N for a linear
        motor).
    """
    _check_common(plant, T, instrument)
    positive("hold", hold, "s")
    nonnegative("ramp_time", ramp_time, "s")
    fm = plant.friction
    if fm is None:
        raise ValueError("presliding_experiment needs a plant with friction")
    if amplitude is None:
        pos, neg = fm.sides()
        amplitude = 0.5 * min(pos.fs, neg.fs)
    positive("amplitude", amplitude, "N·m")
    lv = np.array([0, 0.5, 1, 0.5, 0, -0.5, -1, -0.5, 0.0]) if levels is None else (
        np.asarray(levels, dtype=float).ravel()
    )
    if lv.size == 0 or not np.all(np.isfinite(lv)) or np.any(np.abs(lv) > 1):
        raise ValueError("levels must be finite fractions of amplitude in [-1, 1]")
    nh = max(1, int(round(hold / T)))
    parts = [np.full(nh, a * amplitude) for a in lv]
    nr = int(round(ramp_time / T))
    if nr > 0:
        s = np.arange(nr) / nr
        tri = np.interp(s, [0, 0.25, 0.75, 1.0], [0, 1, -1, 0]) * amplitude
        parts += [tri, np.zeros(nh)]
    u = np.concatenate(parts)
    n_sub = _substeps(plant, T, substeps, 10.0 * fm.velocity_scale_max())
    ctrl = CommandSchedule(T, u / plant.actuator_gain)
    res = _run(plant, ctrl, instrument, u.size, n_sub, None,
               "the torque schedule drives the plant out of the simulated range")
    lead = plant.transmission
    return MeasuredData(
        {
            "time": res.t[:-1],
            "input": _record_torque(res.u, instrument, 1),
            "position": res.signals["y"] / lead,
            "true_position": res.slide_position[:-1] / lead,
        },
        source="<presliding>",
    )


def closed_loop_trajectory(
    plant: PlantModel,
    T: float,
    instrument: Instrument,
    *,
    duration: float = 3.0,
    frequencies_hz: ArrayLike = (1.0, 3.0, 8.0),
    amplitudes: ArrayLike = (0.5, 0.15, 0.15),
    reference: ArrayLike | None = None,
    fade_in: float = 0.25,
    bandwidth_hz: float = 30.0,
    damping: float = 0.7,
    lowpass_hz: float | None = None,
    substeps: int | None = None,
) -> MeasuredData:
    """PD position control tracking a multi-sine: data for :class:`DriveFit`.

    ``u = Kp (r − θm) + Kd (ṙ − Δθm/T)`` with ``Kp = J ωc²``, ``Kd = 2 ζ J ωc``
    (:class:`PositionPD`, commanding ``u / actuator_gain`` volts, on
    :class:`~smcdesign.sim.ClosedLoop`); the velocity is the first difference of the
    quantized measured drive position.

    Parameters
    ----------
    plant : PlantModel
        True plant.
    T : float
        Sample time [s].
    instrument : Instrument
        Measurement chain.
    duration : float
        Length of the run [s] (ignored when ``reference`` is given).
    frequencies_hz, amplitudes : array_like
        Multi-sine components: ``r(t) = w(t) Σ A_i sin(2π f_i t)`` [rad], with a
        ``(1 − cos)`` fade-in ``w`` over ``fade_in`` seconds.
    reference : array_like, optional
        Sampled drive-position reference [rad] to use instead (e.g. S-curves); ṙ by
        differences.
    bandwidth_hz, damping : float
        PD design crossover [Hz] and damping ratio.
    lowpass_hz : float, optional
        2nd-order low-pass on the command [Hz] (structural modes are notched
        automatically, see :func:`output_filters`).
    substeps : int, optional
        Base RK4 substeps per sample (default: :func:`smcdesign.sim.default_substeps` at
        twice the largest reference speed).

    Returns
    -------
    MeasuredData
        ``time`` [s], ``position`` (measured drive position [rad]), ``force`` (recorded
        motor torque [N·m], held over each sample), ``reference`` [rad] and
        ``true_velocity`` [rad/s] (m, N, m/s for a linear motor).
    """
    _check_common(plant, T, instrument)
    positive("bandwidth_hz", bandwidth_hz, "Hz")
    positive("damping", damping, "1")
    nonnegative("fade_in", fade_in, "s")
    if reference is None:
        positive("duration", duration, "s")
        f = np.asarray(frequencies_hz, float).ravel()
        a = np.asarray(amplitudes, float).ravel()
        if f.size == 0 or f.shape != a.shape or not (np.all(np.isfinite(f)) and np.all(f > 0)):
            raise ValueError("frequencies_hz and amplitudes must be equally long, finite, f > 0")
        n = int(round(duration / T))
        t = np.arange(n) * T
        env = np.where(t < fade_in, 0.5 * (1 - np.cos(np.pi * t / max(fade_in, T))), 1.0)
        r = env * np.sum(a[:, None] * np.sin(2 * np.pi * f[:, None] * t[None, :]), axis=0)
    else:
        r = np.asarray(reference, dtype=float).ravel()
        if r.size < 2 or not np.all(np.isfinite(r)):
            raise ValueError("reference must be a finite sampled signal of >= 2 samples [rad]")
        n = r.size
        t = np.arange(n) * T
    rdot = np.gradient(r, T)
    J = _drive_inertia(plant)
    wc = 2 * math.pi * bandwidth_hz
    lead = plant.transmission
    ctrl = PositionPD(T, J * wc**2, 2 * damping * J * wc, transmission=lead,
                      actuator_gain=plant.actuator_gain,
                      filters=output_filters(plant, T, lowpass_hz))
    n_sub = _substeps(plant, T, substeps, 2.0 * float(np.max(np.abs(rdot))) + 1e-12)
    res = _run(plant, ctrl, instrument, n, n_sub, _Samples(r * lead, rdot * lead), _UNSTABLE)
    return MeasuredData(
        {
            "time": np.asarray(t, dtype=float),
            "position": res.signals["y"] / lead,
            "force": _record_torque(res.u, instrument, 2),
            "reference": np.asarray(r, dtype=float),
            "true_velocity": res.x[:-1, plant.drive_velocity],
        },
        source="<trajectory>",
    )
