"""Virtual identification experiments on a known plant (for testing and the testbed).

Each function takes the *true* plant (any :class:`smcdesign.plants.PlantModel`), the sample time and an :class:`Instrument`, and returns
:class:`~smcdesign.identification.data.MeasuredData` in SI units in the friction coordinates
of the plant: screw angle [rad], screw speed [rad/s], motor torque [N·m]. The position is
*measured* the way the rig does it: the slide position x2 [m] by a laser interferometer
(additive noise, then quantization to its resolution), divided by the lead to give the screw
angle. The closed loops are compiled as one CasADi ``mapaccum`` over the samples (plant step
of :class:`smcdesign.sim.openloop.Simulator`: ZOH torque, substepped RK4), so runs of 10⁵–10⁶
samples take well under a second per 10⁵ samples.

Experiments:

(a) :func:`constant_velocity_sweep` — velocity-controlled runs at a list of velocities under a
    PI controller on the first-difference velocity of the quantized position; the mean
    torque once settled against the mean measured velocity is the friction-velocity map
    (paper Fig. 2).
(b) :func:`presliding_experiment` — small open-loop torque steps and a ramp below
    breakaway: presliding responses (paper Fig. 3), for the dynamic fit.
(c) :func:`closed_loop_trajectory` — PD position control tracking a multi-sine (or any
    given reference), recording position and torque, for the drive fit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from smcdesign._core.validate import nonnegative, positive
from smcdesign.identification.data import MeasuredData
from smcdesign.plants.ballscrew import PlantModel
from smcdesign.sim import Simulator, default_substeps

__all__ = [
    "Instrument",
    "HENE_LAMBDA_512",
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
    """Measurement chain of the virtual rig.

    Parameters
    ----------
    quantization : float
        Interferometer resolution on the slide [m]; 0 disables quantization. Default
        632.8 nm / 512 ≈ 1.236 nm (HeNe laser, ×512 interpolation).
    noise_std : float
        Standard deviation of additive white noise on the slide position before
        quantization [m] (air turbulence, electronics, vibration). Default 1 nm.
    torque_noise_std : float
        Standard deviation of additive white noise on the *recorded* torque [N·m] (e.g. a
        current sensor); the plant receives the commanded torque. Default 0.
    seed : int or None
        Seed of the noise generator (``None``: fresh entropy).
    """

    quantization: float = HENE_LAMBDA_512
    noise_std: float = 1e-9
    torque_noise_std: float = 0.0
    seed: int | None = 0

    def __post_init__(self) -> None:
        nonnegative("quantization", self.quantization, "m")
        nonnegative("noise_std", self.noise_std, "m")
        nonnegative("torque_noise_std", self.torque_noise_std, "N·m")
        seed = self.seed
        if seed is not None and (not isinstance(seed, int) or isinstance(seed, bool)):
            raise ValueError(f"seed must be an integer or None, got {self.seed!r}")

    def rng(self) -> np.random.Generator:
        """A fresh generator from :attr:`seed`."""
        return np.random.default_rng(self.seed)

    def measure(self, slide_position: Any, noise: Any) -> Any:
        """Quantized noisy reading [m] of ``slide_position`` [m] (numeric or CasADi)."""
        y = slide_position + noise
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


def _simulator(plant: PlantModel, T: float, substeps: int | None, max_speed: float) -> Simulator:
    """Simulator whose default substeps are sized for the speeds this experiment reaches.

    The default of :class:`Simulator` sizes the RK4 substep for the bristle mode at the
    actuator's top speed; an experiment knows its own speed range (``max_speed`` [rad/s],
    with margin), which usually allows far fewer substeps.
    """
    if substeps is None:
        try:
            substeps = default_substeps(plant, T, max_speed=max_speed)  # type: ignore[call-arg]
        except TypeError:  # older engine without the max_speed rule
            substeps = default_substeps(plant, T)
    return Simulator(plant, T, substeps)


def _drive_inertia(plant: PlantModel) -> float:
    """Inertia seen by the motor at low frequency [kg·m²]."""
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
    if plant.name != "reduced":
        for f0 in plant.modes().frequency_hz:
            if 0 < f0 < 0.45 * fs:
                b, a = iirnotch(float(f0), 1.0, fs=fs)
                out.append(np.array([b[0], b[1], b[2], a[1], a[2]]) / a[0])
    if lowpass_hz is not None and lowpass_hz < 0.45 * fs:
        b, a = butter(2, lowpass_hz, fs=fs)
        out.append(np.array([b[0], b[1], b[2], a[1], a[2]]) / a[0])
    return out


def _closed_loop_run(
    plant: PlantModel,
    sim: Simulator,
    instrument: Instrument,
    law: Any,
    n_ctrl: int,
    exo: FloatArray,
    ctrl0: FloatArray,
    x0: FloatArray,
    filters: list[FloatArray] | None = None,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Run a compiled sampled-data loop.

    ``law(meas_theta, ctrl_state, exo_k) -> (u, new_ctrl_state)`` in CasADi SX; ``exo`` has
    one column per sample (reference signals); the noise row is appended here. The output
    of the law passes through the biquads ``filters`` (transposed direct form II). Returns
    the torques u_k, the measured screw angles θm_k (used for u_k) and the plant states x_k.
    """
    filters = filters or []
    nx = plant.nx
    lead = plant.transmission
    n = exo.shape[1]
    nf = 2 * len(filters)
    xs = ca.SX.sym("xs", nx + n_ctrl + nf)
    w = ca.SX.sym("w", exo.shape[0] + 1)
    x = xs[:nx]
    c = xs[nx:nx + n_ctrl]
    fst = xs[nx + n_ctrl:]
    theta_m = instrument.measure(plant.h(x)[0], w[-1]) / lead
    u, c_new = law(theta_m, c, w[:-1])
    f_new = []
    for i, (b0, b1, b2, a1, a2) in enumerate(filters):
        s1, s2 = fst[2 * i], fst[2 * i + 1]
        y = b0 * u + s1
        f_new += [b1 * u - a1 * y + s2, b2 * u - a2 * y]
        u = y
    xn = sim.step(x, u)
    fn = ca.Function(
        "loop", [xs, w], [ca.vertcat(xn, c_new, *f_new), ca.vertcat(u, theta_m)]
    )
    ctrl0 = np.concatenate([ctrl0, np.zeros(nf)])
    noise: FloatArray = np.zeros(n)
    if instrument.noise_std:
        noise = np.asarray(instrument.rng().normal(0.0, instrument.noise_std, n), dtype=float)
    run = fn.mapaccum("loop_run", n)
    Xdm, Ydm = run(np.concatenate([x0, ctrl0]), np.vstack([exo, noise[None, :]]))
    X = np.asarray(Xdm, dtype=float)
    Y = np.asarray(Ydm, dtype=float)
    states = np.hstack([np.concatenate([x0, ctrl0])[:, None], X])[:nx, :n].T
    if not (np.all(np.isfinite(Y)) and np.all(np.isfinite(states))):
        k = int(np.argmax(~np.all(np.isfinite(states), axis=1)))
        raise FloatingPointError(
            f"the virtual experiment diverged at sample {k} (t = {k * sim.T:.4g} s): the "
            "closed loop is unstable for this plant; lower bandwidth_hz or add lowpass_hz"
        )
    return Y[0].copy(), Y[1].copy(), states


def _record_torque(u: FloatArray, instrument: Instrument, offset: int) -> FloatArray:
    if instrument.torque_noise_std == 0:
        return u
    # a different stream than the position noise (same seed, shifted)
    seed = None if instrument.seed is None else instrument.seed + 7919 * (offset + 1)
    return u + np.random.default_rng(seed).normal(0.0, instrument.torque_noise_std, u.size)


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

    The runs follow each other in the order of ``velocities`` (as on a rig). Velocity is
    the first difference of the quantized screw angle; a PI controller
    ``u = Kp e + Ki ∫e`` with ``Kp = J ωc``, ``Ki = Kp ωc / 4`` (ωc = 2π·``bandwidth_hz``,
    J the plant's effective inertia) holds each reference. Each run first settles for
    ``max(settle_time, settle_travel / |v_slide|)`` and is then averaged over
    ``max(average_time, average_travel / |v_slide|)``: the bristle transient scales with
    travel, not time, so slow runs settle longer.

    Parameters
    ----------
    plant : PlantModel
        True plant (torque input [N·m]).
    T : float
        Sample time [s].
    instrument : Instrument
        Position measurement and torque-record noise.
    velocities : array_like
        Screw-speed references [rad/s], non-zero.
    bandwidth_hz : float
        Velocity-loop crossover [Hz].
    settle_travel, average_travel : float
        Slide travel [m] to discard / to average over.
    settle_time, average_time : float
        Minimum durations [s].
    lowpass_hz : float, optional
        2nd-order low-pass on the torque command [Hz]; structural modes of a two-mass plant
        are notched automatically (:func:`output_filters`).
    substeps : int, optional
        RK4 substeps per sample (default from :func:`smcdesign.sim.openloop.default_substeps`).

    Returns
    -------
    MeasuredData
        One row per run: ``velocity`` (mean measured speed over the window [rad/s]),
        ``force`` (mean torque [N·m]), ``velocity_ref`` [rad/s], ``force_std`` (std of the
        torque samples in the window [N·m]) and ``duration`` (window length [s]).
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
    sim = _simulator(plant, T, substeps, 2.0 * float(np.max(np.abs(vel))))
    lead = plant.transmission
    J = _drive_inertia(plant)
    wc = 2 * math.pi * bandwidth_hz
    kp = J * wc
    ki = kp * wc / 4.0
    refs, windows = [], []
    n0 = 0
    for v in vel:
        v_slide = abs(v) * lead
        ns = max(1, int(math.ceil(max(settle_time, settle_travel / v_slide) / T)))
        na = max(2, int(math.ceil(max(average_time, average_travel / v_slide) / T)))
        refs.append(np.full(ns + na, v))
        windows.append((n0 + ns, n0 + ns + na))
        n0 += ns + na
    ref = np.concatenate(refs)

    def law(theta_m: Any, c: Any, exo: Any) -> tuple[Any, Any]:
        prev, integ = c[0], c[1]
        e = exo[0] - (theta_m - prev) / T
        integ_new = integ + e * T
        u = kp * e + ki * integ_new
        return u, ca.vertcat(theta_m, integ_new)

    x0 = plant.initial_state()
    theta0 = float(instrument.measure(plant.output(x0)[0], 0.0)) / lead
    u, theta_m, _ = _closed_loop_run(
        plant, sim, instrument, law, 2, ref[None, :], np.array([theta0, 0.0]), x0,
        output_filters(plant, T, lowpass_hz),
    )
    u_rec = _record_torque(u, instrument, 0)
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

    Parameters
    ----------
    plant : PlantModel
        True plant, starting at rest with z = 0.
    T : float
        Sample time [s].
    instrument : Instrument
        Position measurement; ``torque_noise_std`` is added to the recorded torque.
    amplitude : float, optional
        Largest torque [N·m]. Default: half the smaller breakaway level of the plant's
        friction (an experimenter sets it below the breakaway torque measured beforehand).
    levels : array_like, optional
        Step levels as fractions of ``amplitude``, each held ``hold`` seconds. Default
        ``0, .5, 1, .5, 0, -.5, -1, -.5, 0``.
    hold : float
        Duration of each level [s].
    ramp_time : float
        Duration of the final triangle 0 → +A → −A → 0 [s] (0: no ramp); followed by a rest
        of ``hold``.
    substeps : int, optional
        RK4 substeps per sample.

    Returns
    -------
    MeasuredData
        ``time`` [s], ``input`` (torque [N·m], held over each sample), ``position``
        (measured screw angle [rad]) and ``true_position`` [rad].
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
    # below breakaway the speed stays small; size the step for a generous 10 vs
    sim = _simulator(plant, T, substeps, 10.0 * fm.velocity_scale_max())
    res = sim.simulate(u)
    x2 = res.slide_position[:-1]
    rng = instrument.rng()
    noise = rng.normal(0.0, instrument.noise_std, x2.size) if instrument.noise_std else 0.0
    pos = np.asarray(instrument.measure(x2, noise), dtype=float) / plant.transmission
    return MeasuredData(
        {
            "time": res.t[:-1],
            "input": _record_torque(u, instrument, 1),
            "position": pos,
            "true_position": x2 / plant.transmission,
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

    ``u = Kp (r − θm) + Kd (ṙ − Δθm/T)`` with ``Kp = J ωc²``, ``Kd = 2 ζ J ωc``; the velocity
    is the first difference of the quantized measured angle.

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
        Sampled position reference [rad] to use instead (e.g. S-curves); ṙ by differences.
    bandwidth_hz, damping : float
        PD design crossover [Hz] and damping ratio.
    lowpass_hz : float, optional
        2nd-order low-pass on the torque command [Hz] (structural modes are notched
        automatically, see :func:`output_filters`).
    substeps : int, optional
        RK4 substeps per sample.

    Returns
    -------
    MeasuredData
        ``time`` [s], ``position`` (measured screw angle [rad]), ``force`` (motor torque
        [N·m], held over each sample), ``reference`` [rad] and ``true_velocity`` [rad/s].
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
    kp = J * wc**2
    kd = 2 * damping * J * wc
    lead = plant.transmission

    def law(theta_m: Any, c: Any, exo: Any) -> tuple[Any, Any]:
        u = kp * (exo[0] - theta_m) + kd * (exo[1] - (theta_m - c[0]) / T)
        return u, ca.vertcat(theta_m)

    x0 = plant.initial_state()
    theta0 = float(instrument.measure(plant.output(x0)[0], 0.0)) / lead
    sim = _simulator(plant, T, substeps, 2.0 * float(np.max(np.abs(rdot))) + 1e-12)
    u, theta_m, states = _closed_loop_run(
        plant, sim, instrument, law, 1, np.vstack([r, rdot]), np.array([theta0]), x0,
        output_filters(plant, T, lowpass_hz),
    )
    return MeasuredData(
        {
            "time": np.asarray(t, dtype=float),
            "position": theta_m,
            "force": _record_torque(u, instrument, 2),
            "reference": np.asarray(r, dtype=float),
            "true_velocity": states[:, plant.drive_velocity],
        },
        source="<trajectory>",
    )
