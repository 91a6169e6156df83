"""The paper's Section 4 on the virtual testbed: experiments, metrics, claim table, report.

``run_study(out_dir)`` runs every experiment of the paper (Figs. 2–12) plus the as-printed
variable-gain variant and the conventional controller with twice the gain, writes
``report.md``, ``metrics.json`` and ``figures/*.png`` (all atomically) and returns the
metrics. The comparison is the paper's: the conventional SMC gets K = mean of the variable
gain measured on the sine test, and 2K; nothing else differs between the controllers.
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from smcdesign import __version__
from smcdesign._core.io import atomic_savefig, atomic_write_text, json_safe
from smcdesign.rig.testbed import Testbed
from smcdesign.sim import SimResult
from smcdesign.sim.metrics import tracking_metrics
from smcdesign.sim.references import Sine, Step

__all__ = ["StudyResult", "run_study", "friction_map", "sweep_to_volts", "CLAIMS"]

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
    runs: dict[str, SimResult] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {
            "smcdesign": __version__,
            "experiments": self.experiments,
            "extra": self.extra,
            "claims": self.claims,
        }


def _metrics(res: SimResult, step: bool, t_step: float | None = None) -> dict[str, Any]:
    s = res.signals
    t = res.t[:-1]
    # K is logged in volts, as the paper plots it; for the fixed-gain runs it is the constant
    return tracking_metrics(
        t, s["r"], s["y"], s["v_cmd"], s.get("K"), step=step,
        t_step=t_step, initial=0.0 if step else None, hf_cutoff_hz=100.0,
    ).to_dict()


def _experiment_set(tb: Testbed) -> tuple[dict[str, SimResult], dict[str, Any]]:
    sine = Sine(1e-6, 2.0)
    steps = {"1um": Step(1e-6, t0=STEP_TIME), "2p5um": Step(2.5e-6, t0=STEP_TIME)}
    runs: dict[str, SimResult] = {}
    info: dict[str, Any] = {}
    vg = tb.smc(gain="variable", pairing="causal")
    runs["vgsmc_sine_1um_2hz"] = tb.run(vg, sine, SINE_DURATION)
    for k, ref in steps.items():
        runs[f"vgsmc_step_{k}"] = tb.run(vg, ref, STEP_DURATION)
    K_mean = float(np.mean(runs["vgsmc_sine_1um_2hz"].signals["K"]))
    info["K_fixed_V"] = K_mean
    smc = tb.smc(gain="fixed", K=K_mean)
    runs["smc_sine_1um_2hz"] = tb.run(smc, sine, SINE_DURATION)
    for k, ref in steps.items():
        runs[f"smc_step_{k}"] = tb.run(smc, ref, STEP_DURATION)
    smc2 = tb.smc(gain="fixed", K=2 * K_mean, name="smc2x")
    runs["smc2x_sine_1um_2hz"] = tb.run(smc2, sine, SINE_DURATION)
    lit = tb.smc(gain="variable", pairing="literal")
    runs["vgsmc_literal_sine_1um_2hz"] = tb.run(lit, sine, SINE_DURATION)
    # not in the paper: the boundary-layer variant (sgn -> sat(S / (Ĵ φ)))
    bl = tb.smc(gain="variable", phi=BOUNDARY_LAYER, name="vgsmc_bl")
    runs["vgsmcbl_sine_1um_2hz"] = tb.run(bl, sine, SINE_DURATION)
    runs["vgsmcbl_step_1um"] = tb.run(bl, steps["1um"], STEP_DURATION)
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
    return runs, info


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


def _claim(claim: str, paper: str, measured: str, ok: bool | None) -> dict[str, Any]:
    return {
        "claim": claim,
        "paper": paper,
        "measured": measured,
        "reproduced": "yes" if ok else ("no" if ok is not None else "n/a"),
    }


CLAIMS = (
    "chatter-free control",
    "voltage bounds",
    "no steady-state error",
    "critically damped steps",
    "conventional SMC lag/bias",
    "2x gain no improvement",
)


def _claims(m: dict[str, dict[str, Any]], extra: dict[str, Any]) -> list[dict[str, Any]]:
    def g(name: str, key: str) -> float:
        v = m[name][key]
        return float("nan") if v is None else float(v)

    out = []
    tv_v, tv_c = g("vgsmc_sine_1um_2hz", "chatter_tv_V_per_s"), g("smc_sine_1um_2hz",
                                                                   "chatter_tv_V_per_s")
    hf_v = g("vgsmc_sine_1um_2hz", "hf_power_share")
    out.append(_claim(
        "Proposed control has no high-frequency chattering (Fig. 5)",
        "no visible chatter",
        f"total variation {tv_v:.1f} V/s (conventional {tv_c:.1f} V/s); "
        f"{100 * hf_v:.1f} % of u power above 100 Hz",
        bool(hf_v < 0.05 and tv_v <= tv_c),
    ))
    umax, umin = g("vgsmc_sine_1um_2hz", "u_max_V"), g("vgsmc_sine_1um_2hz", "u_min_V")
    out.append(_claim(
        "Control voltage bounds about +0.4 V / −0.3 V on the sine (Fig. 5)",
        "+0.4 V / −0.3 V",
        f"{umax:+.3f} V / {umin:+.3f} V",
        bool(abs(umax - 0.4) <= 0.1 and abs(umin + 0.3) <= 0.1),
    ))
    ss = [abs(g(f"vgsmc_step_{k}", "steady_state_error_nm")) for k in ("1um", "2p5um")]
    out.append(_claim(
        "Proposed steps: no steady-state error (Figs. 7, 8)",
        "none visible",
        f"|e_ss| = {ss[0]:.1f} nm (1 µm), {ss[1]:.1f} nm (2.5 µm); resolution 1.24 nm",
        bool(max(ss) <= 5.0),
    ))
    ov = [g(f"vgsmc_step_{k}", "overshoot_pct") for k in ("1um", "2p5um")]
    ideal = extra["ideal_step_overshoot_pct"]
    out.append(_claim(
        "Proposed steps are critically damped (eq. 18, Figs. 7, 8)",
        "smooth, no overshoot",
        f"overshoot {ov[0]:.1f} % (1 µm), {ov[1]:.1f} % (2.5 µm); an ideal frictionless "
        f"plant with a perfect model gives {ideal['K0']:.1f} % at K = 0 but "
        f"{ideal['Kmean']:.1f} % at K = {ideal['K_V']:.3f} V (reaching phase, see below)",
        bool(max(ov) <= 2.0),
    ))
    rv, rc = g("vgsmc_sine_1um_2hz", "rms_error_nm"), g("smc_sine_1um_2hz", "rms_error_nm")
    lag_v = g("vgsmc_sine_1um_2hz", "tracking_lag_s")
    lag_c = g("smc_sine_1um_2hz", "tracking_lag_s")
    ssc = [abs(g(f"smc_step_{k}", "steady_state_error_nm")) for k in ("1um", "2p5um")]
    out.append(_claim(
        "Conventional SMC (K = mean variable gain) shows tracking lag, bias and "
        "steady-state error (Figs. 9–12)",
        "poor tracking, lag, steady-state error",
        f"sine rms {rc:.1f} nm vs {rv:.1f} nm proposed; lag {1e3 * lag_c:.2f} ms vs "
        f"{1e3 * lag_v:.2f} ms; step |e_ss| {ssc[0]:.1f} / {ssc[1]:.1f} nm",
        bool(rc > 1.2 * rv),
    ))
    r2 = g("smc2x_sine_1um_2hz", "rms_error_nm")
    out.append(_claim(
        "Doubling the fixed gain does not improve the conventional SMC",
        "no improvement at K = 0.2",
        f"sine rms {r2:.1f} nm at 2K vs {rc:.1f} nm at K",
        bool(r2 > 0.8 * rc),
    ))
    kl = g("vgsmc_literal_sine_1um_2hz", "K_max_V")
    kc = g("vgsmc_sine_1um_2hz", "K_max_V")
    out.append(_claim(
        "Variable gain as printed (eq. 15, one sample old) stays bounded",
        "implied (Fig. 6: K ≈ 0.1 V)",
        f"K max {kl:.2f} V as printed vs {kc:.3f} V with causal pairing",
        bool(kl < 5 * kc),
    ))
    km = g("vgsmc_sine_1um_2hz", "K_mean_V")
    out.append(_claim(
        "Mean variable gain on the sine ≈ 0.1 V (Fig. 6)",
        "0.1 V",
        f"{km:.3f} V",
        bool(0.05 <= km <= 0.2),
    ))
    return out


def run_study(out_dir: str | Path, *, testbed: Testbed | None = None,
              quick: bool = False, nominal: str = "identified") -> StudyResult:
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
    """
    from smcdesign.study import plots

    if nominal not in ("identified", "config"):
        raise ValueError(f"nominal must be 'identified' or 'config', got {nominal!r}")
    tb = testbed or Testbed.load()
    out = Path(out_dir)
    figs = out / "figures"
    result = StudyResult()
    result.extra["nominal_source"] = nominal
    sweep = None
    if nominal == "identified":
        from smcdesign.rig.identify import identify_testbed

        ident = identify_testbed(tb)
        tb = tb.with_nominal(j_hat=ident.inertia, friction_hat=ident.friction)
        sweep = ident.sweep
        for name, doc in (("static", ident.static_fit), ("drive", ident.drive_fit),
                          ("dynamic", ident.dynamic_fit)):
            atomic_write_text(out / "identification" / f"{name}_fit.json",
                              json.dumps(json_safe(doc), indent=2) + "\n")
        result.extra["identification"] = {
            "warnings": list(ident.warnings),
        }
    true_j = tb.mech.j_rot + (tb.mech.m1 + tb.mech.m2) * tb.mech.lead**2
    result.extra["controller_model"] = {
        "j_hat": tb.j_hat, "j_true": true_j,
        "friction_hat": tb.friction_hat.to_dict(), "friction_true": tb.friction.to_dict(),
    }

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
    pos = fmap["velocity"] > 0
    result.extra["friction_map"] = {
        "velocity_um_s": (fmap["velocity"] * 1e6).tolist(),
        "volts": fmap["volts"].tolist(),
        "positive_threshold_V": float(np.max(fmap["volts"][pos])),
        "negative_threshold_V": float(np.min(fmap["volts"][~pos])),
    }
    n_ol = int(round(1.0 / tb.T))
    volts = np.where(np.arange(n_ol) * tb.T >= 0.1, 0.1, 0.0)
    ol = tb.open_loop(volts)
    result.extra["open_loop_100mV"] = {
        "final_displacement_um": float(ol.slide_position[-1] * 1e6),
        "max_displacement_um": float(np.max(np.abs(ol.slide_position)) * 1e6),
    }

    runs, info = _experiment_set(tb)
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
    result.claims = _claims(result.experiments, result.extra)

    # figures
    def save(fig: Any, name: str) -> str:
        atomic_savefig(fig, figs / name, dpi=110)
        import matplotlib.pyplot as plt

        plt.close(fig)
        return f"figures/{name}"

    fig_paths: dict[str, str] = {}
    fig_paths["fig02"] = save(plots.friction_map_figure(
        fmap["velocity"] * 1e6, fmap["volts"], "Fig. 2 — friction–velocity map (virtual rig)",
        vgrid * 1e6, true_v), "fig02_friction_map.png")
    fig_paths["fig03"] = save(plots.open_loop_figure(
        ol.t[:-1], ol.slide_position[:-1] * 1e6, volts, "Fig. 3 — open-loop response to 100 mV"),
        "fig03_open_loop_100mV.png")
    titles = {
        "vgsmc": "proposed (variable gain)",
        "smc": f"conventional, K = {info['K_fixed_V']:.3f} V",
        "smc2x": f"conventional, K = {2 * info['K_fixed_V']:.3f} V",
        "vgsmc_literal": "variable gain, eq. (15) as printed",
        "vgsmcbl": f"variable gain + boundary layer φ = {BOUNDARY_LAYER:g} rad/s",
        "vgsmcds": "variable gain, Kalman with disturbance state",
        "smcds": "conventional, Kalman with disturbance state",
    }
    for name, res in runs.items():
        s = res.signals
        t = res.t[:-1]
        ctrl = name.rsplit("_sine", 1)[0].rsplit("_step", 1)[0]
        title = titles.get(ctrl, ctrl)
        if name.endswith("_payload"):
            title = f"{title}, slide +{info['payload_kg']:g} kg"
        if "sine" in name:
            if "5um" in name:
                title = f"{title} (5 µm)"
            fig_paths[f"{name}_track"] = save(plots.tracking_figure(
                t, s["r"], s["y"], f"{title}: 1 µm, 2 Hz sine"), f"{name}_tracking.png")
            fig_paths[f"{name}_volts"] = save(plots.voltage_figure(
                t, s["v_cmd"], f"{title}: control voltage"), f"{name}_voltage.png")
            if ctrl.startswith("vgsmc"):
                fig_paths[f"{name}_K"] = save(plots.gain_figure(
                    t, s["K"], f"{title}: switching gain", float(np.mean(s["K"]))),
                    f"{name}_gain.png")
        else:
            fig_paths[f"{name}_step"] = save(plots.step_figure(
                t, s["r"], s["y"], s["v_cmd"], f"{title}: {name.split('_step_')[1]} step"),
                f"{name}.png")
    fig_paths["cmp"] = save(plots.comparison_figure(
        runs["vgsmc_sine_1um_2hz"].t[:-1], runs["vgsmc_sine_1um_2hz"].signals["r"],
        {titles[k.split("_sine")[0]]: runs[k].signals["y"] for k in
         ("vgsmc_sine_1um_2hz", "smc_sine_1um_2hz", "smc2x_sine_1um_2hz")},
        "1 µm, 2 Hz sine: tracking error"), "comparison_sine_error.png")

    metrics_doc = result.to_dict()
    atomic_write_text(out / "metrics.json", json.dumps(json_safe(metrics_doc), indent=2) + "\n")
    atomic_write_text(out / "report.md", _report(result, tb, fig_paths))
    return result


#: Which of our figures reproduces which of the paper's.
PAPER_FIGURES = {
    "vgsmc_sine_1um_2hz_track": "Fig. 4 (proposed, 1 µm 2 Hz tracking)",
    "vgsmc_sine_1um_2hz_volts": "Fig. 5 (proposed, control voltage)",
    "vgsmc_sine_1um_2hz_K": "Fig. 6 (variable switching gain)",
    "vgsmc_step_1um_step": "Fig. 7 (proposed, 1 µm step)",
    "vgsmc_step_2p5um_step": "Fig. 8 (proposed, 2.5 µm step)",
    "smc_sine_1um_2hz_track": "Fig. 9 (conventional, 1 µm 2 Hz tracking)",
    "smc_sine_1um_2hz_volts": "Fig. 10 (conventional, control voltage)",
    "smc_step_1um_step": "Fig. 11 (conventional, 1 µm step)",
    "smc_step_2p5um_step": "Fig. 12 (conventional, 2.5 µm step)",
    "smc2x_sine_1um_2hz_track": "Text of Sec. 4 (conventional, K doubled)",
    "smc2x_sine_1um_2hz_volts": "Text of Sec. 4 (conventional, K doubled)",
}


def _fmt(x: Any, nd: int = 1) -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "–"
    return f"{x:.{nd}f}"


def _model_table(ex: dict[str, Any]) -> str:
    cm = ex["controller_model"]
    src = ex["nominal_source"]
    head = (
        "F̂ and Ĵ were identified on the rig first (virtual PI velocity sweep → static map; "
        "PD multi-sine trajectory → inertia; open-loop presliding steps → σ0, σ1; fit files in "
        "`identification/`)." if src == "identified" else
        "F̂ and Ĵ are the hand estimate of the testbed's `[nominal]` table."
    )
    rows = [head, "", "| parameter | given to the controller | true (rig) | error |",
            "|---|---|---|---|"]

    def row(name: str, hat: float, true: float) -> None:
        err = (hat - true) / true * 100 if true else float("nan")
        rows.append(f"| {name} | {hat:.4g} | {true:.4g} | {err:+.1f} % |")

    row("J [kg·m²]", cm["j_hat"], cm["j_true"])
    fh, ft = cm["friction_hat"], cm["friction_true"]
    for key in ("sigma0", "sigma1", "sigma2", "fc", "fs", "vs"):
        row(key, fh[key], ft[key])
    for key, base in (("fc_neg", "fc"), ("fs_neg", "fs")):
        row(key, fh.get(key, fh[base]), ft.get(key, ft[base]))
    return "\n".join(rows)


def _report(res: StudyResult, tb: Testbed, figs: dict[str, str]) -> str:
    m = res.experiments
    ex = res.extra
    fm = ex["friction_map"]
    lines = [
        "# Variable-gain sliding mode control on the virtual ball-screw rig",
        "",
        f"Generated by `smcdesign reproduce` (smcdesign {__version__}). Every number below was "
        "measured in this run on the virtual testbed (`smcdesign/data/default.toml`): the "
        "two-mass ball-screw model of Table 1 with direction-biased LuGre friction, 5 kHz "
        "sampling, ZOH, one-sample computation delay, a 1.24 nm interferometer with 0.5 nm "
        "noise and a ±10 V DAC. The controllers never see the true values (see the next "
        "section for what they were given).",
        "",
        "## What the controllers were given",
        "",
        _model_table(ex),
        "",
        "## The paper's claims beside the numbers measured here",
        "",
        "| claim | paper | measured here | reproduced |",
        "|---|---|---|---|",
    ]
    for c in res.claims:
        lines.append(f"| {c['claim']} | {c['paper']} | {c['measured']} | {c['reproduced']} |")
    lines += [
        "",
        "## Metrics of every experiment",
        "",
        "| experiment | rms [nm] | max [nm] | e_ss [nm] | overshoot [%] | u min / max [V] "
        "| chatter TV [V/s] | K mean / max [V] |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for name, d in m.items():
        lines.append(
            f"| {name} | {_fmt(d['rms_error_nm'])} | {_fmt(d['max_error_nm'])} | "
            f"{_fmt(d['steady_state_error_nm'])} | {_fmt(d['overshoot_pct'])} | "
            f"{_fmt(d['u_min_V'], 3)} / {_fmt(d['u_max_V'], 3)} | "
            f"{_fmt(d['chatter_tv_V_per_s'])} | {_fmt(d['K_mean_V'], 3)} / "
            f"{_fmt(d['K_max_V'], 3)} |"
        )
    lines += [
        "",
        f"The conventional controller uses K = {ex['K_fixed_V']:.4f} V, the mean of the "
        "variable gain measured on the proposed controller's sine test (the paper's rule), "
        "and twice that for `smc2x`.",
        "",
        "## The rig (Figs. 2 and 3)",
        "",
        f"Constant-velocity PI runs give a breakaway-side level of "
        f"{fm['positive_threshold_V']:+.3f} V for positive and {fm['negative_threshold_V']:+.3f} V "
        "for negative velocities (the paper: ≈ +0.4 V and a smaller negative threshold). "
        "Under 100 mV open loop the slide moves "
        f"{ex['open_loop_100mV']['final_displacement_um']:.3f} µm and stays (spring-like "
        "presliding, Fig. 3).",
        "",
        f"![Fig. 2]({figs['fig02']})",
        "",
        f"![Fig. 3]({figs['fig03']})",
        "",
        "## Variable switching gain: which samples are paired",
        "",
        "Eq. (15) as printed pairs u[k−1] with u_m[k−1] = Ĵθ̈[k−1] + F̂[k−1]; θ̈[k−1] comes "
        "from positions that have not yet felt u[k−1] (nor, with the computation delay, "
        "u[k−2]), so the switching part of u reappears in |u − u_m| and the gain winds up "
        "(`vgsmc_literal` rows). The causal pairing compares the latest acceleration estimate "
        "with the torque that produced it; with the Kalman front end (the paper's θ, θ̇ "
        "estimates) that is the torque applied over the last sample. K then tracks "
        "|J̃θ̈ + F̃| as the paper's eq. (13) argues, and stays bounded.",
        "",
        "## Figures",
        "",
    ]
    for key, path in figs.items():
        if key in ("fig02", "fig03"):
            continue
        label = PAPER_FIGURES.get(key, "Beyond the paper")
        lines += [f"### {label} — `{key}`", "", f"![{label}: {key}]({path})", ""]
    lines += [
        "## Why the steps overshoot",
        "",
        "Eq. (18) holds on the surface S = 0. A step starts off it: S jumps to 2λĴe0 while "
        "∫e = 0, and K sgn(S) drives S back to zero. On the way ∫e grows, and on S = 0 "
        "(ė + 2λe + λ²∫e = 0) the error must change sign to unwind it. The same overshoot "
        "appears on an ideal frictionless plant with a perfect model "
        f"({ex['ideal_step_overshoot_pct']['Kmean']:.1f} % at the study's K, "
        f"{ex['ideal_step_overshoot_pct']['K0']:.1f} % at K = 0), so it is a property of the "
        "surface with its integral term, not of the rig. The paper's Figs. 7–8 may have "
        "used a smoothed command or a reset integral; it does not say.",
        "",
        "## Beyond the paper: estimator and robustness",
        "",
        "The paper estimates θ and θ̇ with a Kalman filter; ours models the friction error "
        "as white torque noise. An alternative gives the filter an input-disturbance state "
        "(a random walk), so that θ̂̈ follows the true acceleration and K = |u − Ĵθ̂̈ − F̂| "
        "measures J̃θ̈ + F̃ directly. Rows `vgsmcds`/`smcds` repeat the sine test with it "
        f"(conventional K = {ex['K_fixed_disturbance_state_V']:.4f} V, the mean of that "
        "variable gain; both controllers always share the estimator). Rows `*_5um_*` repeat "
        f"the sine at 5 µm. Rows `*_payload` run the same controllers on a rig whose slide "
        f"carries {ex['payload_kg']:g} kg more: the Kalman model's flexure mode (ζ = 0.002) "
        "is then mistuned, and the rms error shows how fragile a model-based estimate of a "
        "lightly damped mode is. On our tests the disturbance state was no better with "
        "identified friction and less robust to payload, so it is not the default.",
        "",
        "## Beyond the paper: boundary layer",
        "",
        "The rows `vgsmcbl_*` replace sgn(S) by sat(S/(Ĵφ)) with φ = "
        f"{BOUNDARY_LAYER:g} rad/s. Compare their chatter index and high-frequency power share "
        "with the pure-sign rows: on this rig the lightly damped flexure (126 Hz, ζ = 0.002) "
        "is excited by sign switching, and the boundary layer is what removes the chatter.",
        "",
        "## What this does not show",
        "",
        "- The rig is a model: the friction values, amplifier gain, interferometer and noise "
        "were chosen (each with its reason in `default.toml`) to match what the paper reports "
        "of its rig, not measured on it.",
        "- The paper does not give λ, η or the Kalman tuning; the values used are in "
        "`default.toml` (λ = "
        f"{tb.design.lam:g} 1/s, η = {tb.design.eta:g} V).",
        "",
    ]
    return "\n".join(lines)
