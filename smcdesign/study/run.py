"""The paper's Section 4 on the virtual testbed: the experiments and their metrics.

``run_study(out_dir)`` runs every experiment of the paper (Figs. 2–12) plus the as-printed
variable-gain variant and the conventional controller with twice the gain, writes
``report.md``, ``metrics.json`` and ``figures/*.png`` (or ``.pdf``, ``.svg``: ``fig_format``;
all atomically) and returns the metrics. The comparison is the paper's: the conventional SMC
gets the fixed K the proposed controller's gain amounts to, and 2K; nothing else differs
between the controllers. By default η and that K come from measured data
(:func:`calibrate_gains`: a calibration run's |u − u_m| distribution through
:func:`smcdesign.design.rules.gains_from_data`); ``eta="config"`` keeps the configured η and
K = mean of the variable gain on the sine test.

This module does the computation; the claim table is :mod:`smcdesign.study.claims`, the
Markdown report :mod:`smcdesign.study.report` and the figures :mod:`smcdesign.study.plots`.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from smcdesign import __version__
from smcdesign._core.io import atomic_savefig, atomic_write_csv, atomic_write_text, json_safe
from smcdesign.rig.testbed import Testbed
from smcdesign.sim import SimResult
from smcdesign.sim.chatter import chatter_metrics
from smcdesign.sim.metrics import tracking_metrics
from smcdesign.sim.references import Sine, Step
from smcdesign.study.claims import _beyond, _calibration, _claims

__all__ = [
    "StudyResult",
    "run_study",
    "friction_map",
    "sweep_to_volts",
    "ideal_step_overshoot",
    "low_speed_thresholds",
    "calibrate_gains",
    "ETA_SOURCES",
]

#: Durations of the paper's tests [s] (two periods of the 2 Hz sine; 0.5 s for steps).
SINE_DURATION = 1.0
STEP_DURATION = 0.5
STEP_TIME = 0.05
#: Boundary layer of the extra (non-paper) variant [rad/s of ė + 2λe + λ²∫e]: 0.05 rad/s is
#: 40 µm/s of slide, ~10x the velocity noise of the Kalman estimate.
BOUNDARY_LAYER = 0.05
#: Velocity-loop bandwidth of the Fig. 2 PI runs [Hz]: stable on the two-mass rig with the
#: experiment's notches (100 Hz is not).
SWEEP_BANDWIDTH_HZ = 50.0
#: Kalman disturbance-state random walk of the extra ``*ds*`` rows [N·m per sample]:
#: 0.5 N·m/s, the rate at which F − F̂ changes at a velocity reversal.
DISTURBANCE_NOISE = 1e-4
#: Extra slide payload of the robustness rows [kg] (+17 % slide mass, flexure 126 -> 116 Hz).
PAYLOAD = 2.0
#: Rise time of the shaped-command step variant [s]: 4.5/λ at λ = 150 1/s, slow enough for
#: the surface's double pole at λ to follow without a reaching phase.
STEP_RISE_TIME = 0.03
#: Slowest |velocity| [m/s] up to which the Fig. 2 points count as the low-speed end, where
#: the breakaway levels are read (above it the viscous term σ2 v adds to the level).
LOW_SPEED = 20e-6
#: Where η and the baseline's fixed K come from (``run_study(eta=...)``): ``"data"`` applies
#: :func:`smcdesign.design.rules.gains_from_data` to a calibration run, ``"config"`` keeps
#: ``[controller] eta`` and the paper's K = mean of the variable gain.
ETA_SOURCES = ("data", "config")
#: Quantile of the one-sample growth of |u − u_m| that η covers (gains_from_data): the
#: one-sample-old gain exceeds the model error at 95 % of the calibration samples.
ETA_QUANTILE = 0.95
#: Start of the calibration run skipped by the rule [s]: the Kalman filter's initial
#: transient (its slowest pole settles within a few ms at 5 kHz).
CALIBRATION_SKIP = 0.01


def friction_map(tb: Testbed, velocities: Any = None) -> dict[str, np.ndarray]:
    """Fig. 2: constant-velocity runs under PI velocity control; mean voltage once settled.

    The runs are :func:`smcdesign.identification.constant_velocity_sweep` on the testbed's
    true plant through its interferometer: the same experiment whose data the static
    friction fit uses.

    Parameters
    ----------
    tb : Testbed
        The rig.
    velocities : array_like, optional
        Slide velocities [m/s] (default ±2 … 1000 µm/s, 9 per side).

    Returns
    -------
    dict
        ``velocity`` (mean measured slide velocity [m/s]), ``volts`` (mean command [V]),
        ``volts_std`` [V].
    """
    from smcdesign.rig.experiments import Instrument, constant_velocity_sweep

    if velocities is None:
        mags = np.array([2, 5, 10, 20, 50, 100, 200, 500, 1000]) * 1e-6
        velocities = np.concatenate([-mags[::-1], mags])
    vel = np.asarray(velocities, float)
    ins = Instrument(quantization=tb.instruments.quantization,
                     noise_std=tb.instruments.noise_std, seed=tb.instruments.seed)
    sweep = constant_velocity_sweep(tb.true_plant(), tb.T, ins, vel / tb.mech.lead,
                                    bandwidth_hz=SWEEP_BANDWIDTH_HZ)
    return sweep_to_volts(tb, sweep)


def low_speed_thresholds(tb: Testbed, velocity: Any, volts: Any) -> dict[str, Any]:
    """Fig. 2's breakaway levels, read at the low-speed end of the map.

    Each side's level is the mean command of its points with |v| ≤ :data:`LOW_SPEED` (the
    slowest point if none is that slow): there the viscous term is negligible and the level
    is the friction's static part, which the paper's "+0.4 V" describes. Beside it the true
    friction's steady-state level at the same velocities (the rig's law before its effects).

    Returns
    -------
    dict
        ``positive_threshold_V``, ``negative_threshold_V`` (measured), ``*_true_V`` (the true
        law at the same velocities) and ``*_velocity_um_s`` (the velocities read).
    """
    from smcdesign.friction.lugre import LuGre

    vel = np.asarray(velocity, float)
    vv = np.asarray(volts, float)
    out: dict[str, Any] = {}
    for side, sel in (("positive", vel > 0), ("negative", vel < 0)):
        if not sel.any():
            out.update({f"{side}_threshold_V": None, f"{side}_threshold_true_V": None,
                        f"{side}_threshold_velocity_um_s": []})
            continue
        mag = np.abs(vel[sel])
        pick = mag <= LOW_SPEED * (1 + 1e-9)
        if not pick.any():
            pick = mag == mag.min()
        v_sel = vel[sel][pick]
        true = LuGre(tb.friction).steady_state(v_sel / tb.mech.lead) / tb.mech.k_u
        out[f"{side}_threshold_V"] = float(np.mean(vv[sel][pick]))
        out[f"{side}_threshold_true_V"] = float(np.mean(true))
        out[f"{side}_threshold_velocity_um_s"] = (v_sel * 1e6).tolist()
    return out


def sweep_to_volts(tb: Testbed, sweep: Any) -> dict[str, np.ndarray]:
    """Convert a sweep (screw speed [rad/s], torque [N·m]) to slide m/s and command volts."""
    k_u = tb.mech.k_u  # the command that produced the recorded torque
    return {
        "velocity": np.asarray(sweep["velocity"]) * tb.mech.lead,
        "volts": np.asarray(sweep["force"]) / k_u,
        "volts_std": np.asarray(sweep["force_std"]) / k_u,
    }


@dataclass
class StudyResult:
    """Everything the study measured."""

    experiments: dict[str, dict[str, Any]] = field(default_factory=dict)
    extra: dict[str, Any] = field(default_factory=dict)
    claims: list[dict[str, Any]] = field(default_factory=list)
    calibration: list[dict[str, Any]] = field(default_factory=list)
    beyond: list[dict[str, Any]] = field(default_factory=list)
    runs: dict[str, SimResult] = field(default_factory=dict)
    calibration_run: SimResult | None = None

    def to_dict(self) -> dict[str, Any]:
        return {
            "smcdesign": __version__,
            "experiments": self.experiments,
            "extra": {k: v for k, v in self.extra.items()
                      if k not in ("regime_map", "gains_from_data")},
            "claims": self.claims,
            "calibration": self.calibration,
            "beyond_the_paper": self.beyond,
            "regime_map": self.extra.get("regime_map"),
            "gains_from_data": self.extra.get("gains_from_data"),
        }


def _metrics(res: SimResult, step: bool, t_step: float | None = None) -> dict[str, Any]:
    s = res.signals
    t = res.t[:-1]
    # K is logged in volts, as the paper plots it; for the fixed-gain runs it is the constant
    out: dict[str, Any] = tracking_metrics(
        t, s["r"], s["y"], s["v_cmd"], s.get("K"), step=step,
        t_step=t_step, initial=0.0 if step else None, hf_cutoff_hz=100.0,
    ).to_dict()
    # the switching band of u and the slide vibration it causes (same cutoff for all runs)
    ch = chatter_metrics(t, s["v_cmd"], s["r"] - s["y"], cutoff_hz=100.0).to_dict()
    out.update({
        "chatter_frequency_hz": ch["frequency_hz"],
        "chatter_band_hz": [ch["band_low_hz"], ch["band_high_hz"]],
        "chatter_amplitude_V": ch["amplitude_V"],
        "chatter_hf_rms_V": ch["hf_rms_V"],
        "chatter_vibration_nm": ch["vibration_nm"],
        "hf_error_nm": ch["hf_error_nm"],
    })
    return out


def _preset_supported() -> bool:
    from smcdesign.controllers.smc import SMCParams

    return any(f.name == "preset_integral" for f in dataclasses.fields(SMCParams))


def _smc(tb: Testbed, *, gain: str = "variable", K: float = 0.0, phi: float | None = None,
         preset: bool = False, name: str | None = None) -> Any:
    """A controller of the study (:meth:`Testbed.smc`), with the integral preset if asked."""
    if preset:
        return tb.smc(gain=gain, K=K, phi=phi, name=name, preset_integral=True)
    return tb.smc(gain=gain, K=K, phi=phi, name=name)


def calibrate_gains(tb: Testbed, run: SimResult) -> dict[str, Any]:
    """η and the baseline's fixed K from a calibration run's |u − u_m| (issue #10, item 3).

    ``run`` is the causal VGSMC on the sine with the configuration's η. Its logged gain is
    K[k] = |u − u_m|[k] + η_config in the controller's own pairing (the torque that produced
    the latest acceleration estimate against u_m[k]), so |u − u_m| = K − η_config exactly;
    :func:`smcdesign.design.rules.gains_from_data` turns that distribution into η (the
    :data:`ETA_QUANTILE` quantile of its one-sample growth) and K = mean|u − u_m| + η.

    Returns
    -------
    dict
        JSON-safe: ``eta_V``, ``K_V``, ``eta_config_V``, the distribution (``mean_abs_V``,
        ``median_abs_V``, ``p95_abs_V``, ``max_abs_V``), ``coverage``, ``eta_quantile``,
        ``skip_s``, ``n`` and ``binding``.
    """
    from smcdesign.design.rules import gains_from_data

    d = np.asarray(run.signals["K"], float) - tb.design.eta
    g = gains_from_data(d, np.zeros_like(d), eta_quantile=ETA_QUANTILE,
                        start=int(round(CALIBRATION_SKIP / tb.T)))
    return {
        "rule": (f"eta = {ETA_QUANTILE:g}-quantile of |d[k]| - |d[k-1]|, K = mean|d| + eta, "
                 "d = u - u_m of the calibration run (smcdesign.design.rules.gains_from_data)"),
        "calibration_run": "vgsmc (causal), sine 1 um 2 Hz, eta from [controller]",
        "eta_V": g.eta, "K_V": g.K, "eta_config_V": tb.design.eta,
        "mean_abs_V": g.mean_abs, "median_abs_V": g.median_abs, "p95_abs_V": g.p95_abs,
        "max_abs_V": g.max_abs, "coverage": g.coverage, "eta_quantile": g.eta_quantile,
        "skip_s": CALIBRATION_SKIP, "n": g.n, "binding": g.binding,
    }


def _experiment_set(tb: Testbed, eta: str = "data"
                    ) -> tuple[dict[str, SimResult], dict[str, Any], Testbed]:
    """The study's runs; with ``eta="data"`` η and the baseline's K come from a calibration
    run (:func:`calibrate_gains`). Returns the runs, their facts and the testbed whose
    design carries the η used."""
    sine = Sine(1e-6, 2.0)
    steps = {"1um": Step(1e-6, t0=STEP_TIME), "2p5um": Step(2.5e-6, t0=STEP_TIME)}
    runs: dict[str, SimResult] = {}
    info: dict[str, Any] = {}
    # steps run with the integral preset (S = 0 when the step arrives) where the controller
    # has it; the paper's law as printed (∫e from 0) and a shaped command are variants
    preset = _preset_supported()
    info["step_integral_preset"] = preset
    info["step_rise_time_s"] = STEP_RISE_TIME
    vg = tb.smc(gain="variable", pairing="causal")
    first = tb.run(vg, sine, SINE_DURATION)
    K_data: float | None = None
    info["eta_source"] = eta
    if eta == "data":
        cal = calibrate_gains(tb, first)
        info["gains_from_data"] = cal
        info["calibration_run"] = first
        K_data = float(cal["K_V"])
        tb = dataclasses.replace(tb, design=dataclasses.replace(tb.design, eta=cal["eta_V"]))
        vg = tb.smc(gain="variable", pairing="causal")
        first = tb.run(vg, sine, SINE_DURATION)
    info["eta_V"] = tb.design.eta
    vg_step = _smc(tb, gain="variable", preset=preset)
    runs["vgsmc_sine_1um_2hz"] = first
    for k, ref in steps.items():
        runs[f"vgsmc_step_{k}"] = tb.run(vg_step, ref, STEP_DURATION)
    if preset:
        runs["vgsmc_step_1um_nopreset"] = tb.run(vg, steps["1um"], STEP_DURATION)
    runs["vgsmc_step_1um_shaped"] = tb.run(
        vg, Step(1e-6, t0=STEP_TIME, rise_time=STEP_RISE_TIME), STEP_DURATION)
    # the baseline's K: from the data rule, or the paper's mean of the variable gain
    K_vg = float(np.mean(runs["vgsmc_sine_1um_2hz"].signals["K"]))
    info["K_mean_variable_V"] = K_vg
    K_mean = K_vg if K_data is None else K_data
    info["K_fixed_V"] = K_mean
    smc = tb.smc(gain="fixed", K=K_mean)
    smc_step = _smc(tb, gain="fixed", K=K_mean, preset=preset)
    runs["smc_sine_1um_2hz"] = tb.run(smc, sine, SINE_DURATION)
    for k, ref in steps.items():
        runs[f"smc_step_{k}"] = tb.run(smc_step, ref, STEP_DURATION)
    smc2 = tb.smc(gain="fixed", K=2 * K_mean, name="smc2x")
    runs["smc2x_sine_1um_2hz"] = tb.run(smc2, sine, SINE_DURATION)
    lit = tb.smc(gain="variable", pairing="literal")
    runs["vgsmc_literal_sine_1um_2hz"] = tb.run(lit, sine, SINE_DURATION)
    # not in the paper: the boundary-layer variant (sgn -> sat(S / (Ĵ φ)))
    bl = tb.smc(gain="variable", phi=BOUNDARY_LAYER, name="vgsmc_bl")
    runs["vgsmcbl_sine_1um_2hz"] = tb.run(bl, sine, SINE_DURATION)
    runs["vgsmcbl_step_1um"] = tb.run(_smc(tb, phi=BOUNDARY_LAYER, name="vgsmc_bl",
                                           preset=preset), steps["1um"], STEP_DURATION)
    # the conventional controller with the same boundary layer, at the mean of that gain
    K_bl = float(np.mean(runs["vgsmcbl_sine_1um_2hz"].signals["K"]))
    info["K_fixed_boundary_layer_V"] = K_bl
    runs["smcbl_sine_1um_2hz"] = tb.run(tb.smc(gain="fixed", K=K_bl, phi=BOUNDARY_LAYER,
                                               name="smc_bl"), sine, SINE_DURATION)
    info["boundary_layer_rad_per_s"] = BOUNDARY_LAYER
    # not in the paper: a larger amplitude, and the estimator without a disturbance state
    big = Sine(5e-6, 2.0)
    runs["vgsmc_sine_5um_2hz"] = tb.run(vg, big, SINE_DURATION)
    runs["smc_sine_5um_2hz"] = tb.run(smc, big, SINE_DURATION)
    vg_ds = tb.smc(gain="variable", disturbance_noise=DISTURBANCE_NOISE, name="vgsmcds")
    runs["vgsmcds_sine_1um_2hz"] = tb.run(vg_ds, sine, SINE_DURATION)
    K_ds = float(np.mean(runs["vgsmcds_sine_1um_2hz"].signals["K"]))
    info["K_fixed_disturbance_state_V"] = K_ds
    smc_ds = tb.smc(gain="fixed", K=K_ds, disturbance_noise=DISTURBANCE_NOISE, name="smcds")
    runs["smcds_sine_1um_2hz"] = tb.run(smc_ds, sine, SINE_DURATION)
    # not in the paper: the same controllers on a rig whose slide carries 2 kg more
    heavy = dataclasses.replace(tb, mech=dataclasses.replace(tb.mech, m2=tb.mech.m2 + PAYLOAD))
    runs["vgsmc_sine_1um_2hz_payload"] = heavy.run(vg, sine, SINE_DURATION)
    runs["smc_sine_1um_2hz_payload"] = heavy.run(smc, sine, SINE_DURATION)
    info["payload_kg"] = PAYLOAD
    return runs, info, tb


def ideal_step_overshoot(tb: Testbed, K: float, amplitude: float = 1e-6) -> float:
    """Overshoot [%] of the fixed-gain SMC step on an ideal plant (independent check).

    Frictionless reduced-order plant, perfect model (Ĵ = J), no delay, no noise: what eq. (5)
    with switching gain ``K`` [V] gives by itself. With K > 0 the step starts off the
    surface (S = 2λĴe0); the reaching phase builds up ∫e, which the sliding motion on S = 0
    must unwind, so the error overshoots even though eq. (18) has a double real pole.
    """
    from smcdesign.controllers import SlidingModeController, SMCParams
    from smcdesign.friction.lugre import LuGreParams
    from smcdesign.plants.ballscrew import reduced_order_model
    from smcdesign.sim.closedloop import ClosedLoop, Instruments
    from smcdesign.sim.metrics import overshoot_pct

    # negligible friction: σ0 z stays < 1e-9 N·m over the run, g = 1 keeps the model non-stiff
    negligible = LuGreParams(sigma0=1e-6, sigma1=0.0, sigma2=0.0, fc=1.0, fs=1.0, vs=1.0)
    plant = reduced_order_model(tb.nominal_mech(), negligible)
    c = SlidingModeController(SMCParams(
        lam=tb.design.lam, j_hat=plant.mech.inertia, k_u=plant.mech.k_u, lead=plant.mech.lead,
        gain="fixed", K=K, delay=0, T=tb.T))
    r = ClosedLoop(plant, c, Instruments(delay=0)).run(STEP_DURATION,
                                                       Step(amplitude, t0=STEP_TIME))
    return float(overshoot_pct(r.t[:-1], r.slide_position[:-1], 0.0, amplitude))


def run_study(out_dir: str | Path, *, testbed: Testbed | None = None,
              quick: bool = False, nominal: str = "identified",
              progress: Any = None, fig_format: str = "png", eta: str = "data") -> StudyResult:
    """Run the paper's study on the virtual testbed and write the report to ``out_dir``.

    Parameters
    ----------
    out_dir : path
        Output folder (``report.md``, ``metrics.json``, ``figures/``).
    testbed : Testbed, optional
        The rig (default: the bundled config).
    quick : bool
        Fewer friction-map points (for tests); the closed-loop tests are unchanged.
    nominal : {"identified", "config"}
        Where the controllers' F̂ and Ĵ come from: ``"identified"`` runs the virtual
        experiments and fits (:func:`smcdesign.rig.identify.identify_testbed`) first, as on a
        real rig; ``"config"`` uses the hand estimate in the testbed's ``[nominal]`` table.
    progress : bool or callable, optional
        ``True``: a progress bar over the study's stages on stderr (when it is a terminal);
        a callable ``(i, n)`` is called after each stage (:class:`smcdesign._core.progress.
        Stages`).
    fig_format : {"png", "pdf", "svg"}
        File format of every figure in ``figures/`` (the report links the files written).
    eta : {"data", "config"}
        Where η and the conventional controller's K come from. ``"data"`` (default): a
        calibration run of the causal VGSMC on the 1 µm sine with ``[controller] eta`` as
        the start, then η and K from its |u − u_m| distribution
        (:func:`calibrate_gains`); every experiment and the regime map use that η. Its
        signals are written to ``calibration/vgsmc_calibration_sine.csv``.
        ``"config"``: η as configured and K = mean of the variable gain on the sine.
    """
    from smcdesign._core.progress import Stages

    # report.py imports this module (StudyResult, BOUNDARY_LAYER): import it here
    from smcdesign.study import plots
    from smcdesign.study.report import _report

    if nominal not in ("identified", "config"):
        raise ValueError(f"nominal must be 'identified' or 'config', got {nominal!r}")
    if eta not in ETA_SOURCES:
        raise ValueError(f"eta must be one of {list(ETA_SOURCES)}, got {eta!r}")
    if fig_format not in plots.FIGURE_FORMATS:
        raise ValueError(f"fig_format must be one of {list(plots.FIGURE_FORMATS)}, "
                         f"got {fig_format!r}")
    tb = testbed or Testbed.load()
    stages = Stages(progress, total=6, desc="reproduce")
    out = Path(out_dir)
    figs = out / "figures"
    result = StudyResult()
    result.extra["nominal_source"] = nominal
    sweep = None
    if nominal == "identified":
        from smcdesign.rig.identify import identify_testbed

        ident = identify_testbed(tb)  # (its own stages are not shown: one bar at a time)
        tb = tb.with_nominal(j_hat=ident.inertia, friction_hat=ident.friction)
        sweep = ident.sweep
        for name, doc in (("static", ident.static_fit), ("drive", ident.drive_fit),
                          ("dynamic", ident.dynamic_fit)):
            atomic_write_text(out / "identification" / f"{name}_fit.json",
                              json.dumps(json_safe(doc), indent=2) + "\n")
        result.extra["identification"] = {
            "success": ident.success,
            "convergence": {k: dict(v) for k, v in ident.convergence.items()},
            "warnings": list(ident.warnings),
        }
    stages.step("friction map")
    from smcdesign.study.regime import true_inertia

    result.extra["controller_model"] = {
        "j_hat": tb.j_hat, "j_true": true_inertia(tb),
        "k_u_hat": tb.k_u_hat, "k_u_true": float(getattr(tb, "true_k_u", tb.mech.k_u)),
        "friction_hat": tb.friction_hat.to_dict(), "friction_true": tb.friction.to_dict(),
    }
    effects = getattr(tb, "effects", None)
    result.extra["rig_effects"] = None if effects is None else effects.to_dict()

    # Fig. 2: friction-velocity map; Fig. 3: open loop 100 mV
    # the identification sweep is the Fig. 2 experiment; without identification run it here
    if sweep is not None:
        fmap = sweep_to_volts(tb, sweep)
    else:
        vels = np.array([-100e-6, -10e-6, 10e-6, 100e-6]) if quick else None
        fmap = friction_map(tb, vels)
    # NaN between the two branches so the plotted curve does not join them through zero
    vgrid = np.concatenate([-np.logspace(-6, -3, 100)[::-1], [np.nan], np.logspace(-6, -3, 100)])
    from smcdesign.friction.lugre import LuGre

    true_v = LuGre(tb.friction).steady_state(vgrid / tb.mech.lead) / tb.mech.k_u
    result.extra["friction_map"] = {
        "velocity_um_s": (fmap["velocity"] * 1e6).tolist(),
        "volts": fmap["volts"].tolist(),
        **low_speed_thresholds(tb, fmap["velocity"], fmap["volts"]),
    }
    n_ol = int(round(1.0 / tb.T))
    volts = np.where(np.arange(n_ol) * tb.T >= 0.1, 0.1, 0.0)
    ol = tb.open_loop(volts)
    result.extra["open_loop_100mV"] = {
        "final_displacement_um": float(ol.slide_position[-1] * 1e6),
        "max_displacement_um": float(np.max(np.abs(ol.slide_position)) * 1e6),
    }

    stages.step("closed-loop experiments")
    runs, info, tb = _experiment_set(tb, eta)
    stages.step("metrics and figures")
    result.calibration_run = info.pop("calibration_run", None)
    if result.calibration_run is not None:
        # the signals the rule and an independent check need, one row per sample
        cal = result.calibration_run
        n = cal.u.size
        atomic_write_csv(out / "calibration" / "vgsmc_calibration_sine.csv",
                         {"t": cal.t[:n], **{k: np.asarray(cal.signals[k])[:n] for k in
                                             ("r", "y", "v_cmd", "u_m", "K")}}, digits=12)
    result.extra.update(info)
    result.runs = runs
    for name, res in runs.items():
        step = "step" in name
        result.experiments[name] = _metrics(res, step, STEP_TIME if step else None)
        result.experiments[name]["controller"] = name.split("_")[0]
        result.experiments[name]["duration_s"] = float(res.t[-1])
    result.extra["ideal_step_overshoot_pct"] = {
        "K_V": info["K_fixed_V"],
        "K0": ideal_step_overshoot(tb, 0.0),
        "Kmean": ideal_step_overshoot(tb, info["K_fixed_V"]),
    }
    result.extra["instruments"] = {
        "quantization_m": tb.instruments.quantization, "noise_std_m": tb.instruments.noise_std,
        "delay_samples": tb.instruments.delay, "u_max_V": tb.instruments.u_max,
        "sample_time_s": tb.T,
    }
    m = tb.mech
    result.extra["flexure_mode"] = {
        "frequency_hz": float(np.sqrt(m.k_f / m.m2) / (2 * np.pi)),
        "damping_ratio": float(m.b_f / (2 * np.sqrt(m.k_f * m.m2))),
    }
    try:  # the model error the controllers faced on the sine, |J̃θ̈ + F̃| [V]
        from smcdesign.rig import residual_disturbance
    except ImportError:  # pragma: no cover - a rig module without it
        pass
    else:
        result.extra["residual_disturbance"] = {
            k: residual_disturbance(tb, tb.nominal_plant(), runs[k])
            for k in ("vgsmc_sine_1um_2hz", "smc_sine_1um_2hz")}

    stages.step("regime map")
    from smcdesign.study.regime import REGIME_DURATION, SWEEPS, run_regime_map

    # quick (tests): three levels per sweep (the ends and the error-free one), shorter runs
    sweeps = ({k: (v[0], v[len(v) // 2], v[-1]) for k, v in SWEEPS.items()} if quick
              else None)
    result.extra["regime_map"] = run_regime_map(
        tb, realistic=tb, duration=REGIME_DURATION / 2 if quick else REGIME_DURATION,
        phi=BOUNDARY_LAYER, sweeps=sweeps)
    result.claims = _claims(result.experiments, result.extra)
    result.calibration = _calibration(result.experiments, result.extra)
    result.beyond = _beyond(result.experiments, result.extra)

    # figures, in ``fig_format``; titles and units from each run's data
    def save(fig: Any, name: str) -> str:
        fname = f"{name}.{fig_format}"
        # zlib level 3 instead of PIL's 6: a third of the encoding time, ~5 % larger files
        opts = {"pil_kwargs": {"compress_level": 3}} if fig_format == "png" else {}
        atomic_savefig(fig, figs / fname, dpi=110, **opts)
        import matplotlib.pyplot as plt

        plt.close(fig)
        return f"figures/{fname}"

    fig_paths: dict[str, str] = {}
    fig_paths["fig02"] = save(plots.friction_map_figure(
        fmap["velocity"], fmap["volts"], "Fig. 2 — friction–velocity map (virtual rig)",
        vgrid, true_v), "fig02_friction_map")
    fig_paths["fig03"] = save(plots.open_loop_figure(
        ol.t[:-1], ol.slide_position[:-1], volts,
        f"Fig. 3 — open-loop response to {volts.max() * 1e3:.3g} mV"),
        "fig03_open_loop_100mV")
    titles = {
        "vgsmc": "proposed (variable gain)",
        "smc": f"conventional, K = {info['K_fixed_V']:.3f} V",
        "smc2x": f"conventional, K = {2 * info['K_fixed_V']:.3f} V",
        "vgsmc_literal": "variable gain, eq. (15) as printed",
        "vgsmcbl": f"variable gain + boundary layer φ = {BOUNDARY_LAYER:g} rad/s",
        "vgsmcds": "variable gain, Kalman with disturbance state",
        "smcds": "conventional, Kalman with disturbance state",
        "smcbl": (f"conventional, K = {info['K_fixed_boundary_layer_V']:.3f} V + boundary "
                  f"layer φ = {BOUNDARY_LAYER:g} rad/s"),
    }
    step_variant = {"_nopreset": "∫e from 0 (the law as printed)",
                    "_shaped": f"shaped command ({1e3 * STEP_RISE_TIME:g} ms rise), no preset"}
    for name, res in runs.items():
        s = res.signals
        t = res.t[:-1]
        ctrl = name.rsplit("_sine", 1)[0].rsplit("_step", 1)[0]
        title = titles.get(ctrl, ctrl)
        if name.endswith("_payload"):
            title = f"{title}, slide +{info['payload_kg']:g} kg"
        if "sine" in name:
            # tracking, error, control voltage (and the variable gain) in one figure
            vg = ctrl.startswith("vgsmc")
            fig_paths[name] = save(plots.sine_experiment_figure(
                t, s["r"], s["y"], s["v_cmd"], f"{title}: {plots.describe_sine(t, s['r'])}",
                K=s["K"] if vg else None, K_fixed=float(np.mean(s["K"])) if vg else None),
                name)
        else:
            variant = next((v for k, v in step_variant.items() if name.endswith(k)),
                           "integral preset" if info["step_integral_preset"] else "")
            fig_paths[f"{name}_step"] = save(plots.step_figure(
                t, s["r"], s["y"], s["v_cmd"],
                f"{title}: {plots.describe_step(s['r'])}" + (f", {variant}" if variant
                                                             else "")), name)
    ref = runs["vgsmc_sine_1um_2hz"]
    fig_paths["cmp"] = save(plots.comparison_figure(
        ref.t[:-1], ref.signals["r"],
        {titles[k.split("_sine")[0]]: runs[k].signals["y"] for k in
         ("vgsmc_sine_1um_2hz", "smc_sine_1um_2hz", "smc2x_sine_1um_2hz")},
        f"{plots.describe_sine(ref.t[:-1], ref.signals['r'])}: tracking error"),
        "comparison_sine_error")

    rm = result.extra["regime_map"]
    fig_paths["regime"] = save(plots.regime_figure(
        rm, f"Regime map: {1e3 * rm['duration_s']:g} ms of the "
            f"{plots.describe_sine(ref.t[:-1], ref.signals['r'])}, one model error at a time"),
        "regime_map")

    metrics_doc = result.to_dict()
    atomic_write_text(out / "metrics.json", json.dumps(json_safe(metrics_doc), indent=2) + "\n")
    stages.step("report")
    atomic_write_text(out / "report.md", _report(result, tb, fig_paths))
    stages.step()
    stages.close()
    return result
