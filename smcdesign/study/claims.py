"""The paper's claims, the rig's calibration targets and the project's own findings.

Three tables, kept apart so that no verdict on the paper's method rests on a number that only
describes its rig:

- :func:`_claims`: only what the paper claims of its method (chatter, steps without
  steady-state error, critically damped steps, the conventional controller's lag and bias,
  doubling its gain not helping), each with the number measured on the realistic rig and
  whether it holds;
- :func:`_calibration`: what the paper reports of its rig (mean switching gain ≈ 0.1 V,
  breakaway near +0.4 V and a smaller negative threshold, read at the low-speed end; the
  control voltage's range; the spring-like open-loop response), i.e. targets the virtual rig
  is calibrated to, not claims;
- :func:`_beyond`: what this project found that the paper does not say (eq. 15 as printed
  winds up, 2K beats K, the integral preset, the boundary layer, the residual disturbance,
  the regime map).

:data:`CLAIMS` names the paper's claims. Every row is generated from the metrics.
"""

from __future__ import annotations

import math
from typing import Any

__all__ = ["CLAIMS", "CALIBRATION_TARGETS"]

#: The paper's claims about its method (rows of the claim table, in order).
CLAIMS = (
    "chatter-free control",
    "no steady-state error",
    "critically damped steps",
    "conventional SMC lag/bias",
    "2x gain no improvement",
)
#: What the paper reports of its rig (rows of the calibration table, in order).
CALIBRATION_TARGETS = (
    "mean variable gain",
    "positive breakaway",
    "negative threshold",
    "voltage bounds",
    "open-loop presliding",
)
#: Step acceptance on the realistic rig with the integral preset (issue #10): overshoot [%]
#: and |steady-state error| [nm].
STEP_OVERSHOOT_MAX_PCT = 5.0
STEP_ESS_MAX_NM = 5.0


def _claim(claim: str, paper: str, measured: str, ok: bool | None) -> dict[str, Any]:
    return {
        "claim": claim,
        "paper": paper,
        "measured": measured,
        "reproduced": "yes" if ok else ("no" if ok is not None else "n/a"),
    }


def _num(d: dict[str, Any], key: str) -> float:
    v = d.get(key)
    return float("nan") if v is None else float(v)


def _claims(m: dict[str, dict[str, Any]], extra: dict[str, Any]) -> list[dict[str, Any]]:
    """The paper's claims about its method, each with the number measured here."""
    def g(name: str, key: str) -> float:
        return _num(m[name], key)

    q_nm = 1e9 * float(extra.get("instruments", {}).get("quantization_m", math.nan))
    out = []
    v, c = "vgsmc_sine_1um_2hz", "smc_sine_1um_2hz"
    amp_v, amp_c = g(v, "chatter_amplitude_V"), g(c, "chatter_amplitude_V")
    f_v, f_c = g(v, "chatter_frequency_hz"), g(c, "chatter_frequency_hz")
    vib_v, vib_c = g(v, "chatter_vibration_nm"), g(c, "chatter_vibration_nm")
    tv_v, tv_c = g(v, "chatter_tv_V_per_s"), g(c, "chatter_tv_V_per_s")
    # "chatter-free": the switching band no larger than the conventional one's (same
    # switching function: both sign), and the slide vibration it causes below one count of
    # the interferometer or no larger than the conventional controller's
    ok = bool(amp_v <= 1.1 * amp_c and vib_v <= max(q_nm, 1.1 * vib_c))
    out.append(_claim(
        "Proposed control has no high-frequency chattering (Fig. 5)",
        "no visible chatter (vs. the conventional SMC)",
        f"switching band ±{1e3 * amp_v:.1f} mV at {f_v:.0f} Hz, slide vibration "
        f"{vib_v:.2f} nm in that band (conventional: ±{1e3 * amp_c:.1f} mV at {f_c:.0f} Hz, "
        f"{vib_c:.2f} nm; resolution {q_nm:.2f} nm); TV {tv_v:.1f} vs {tv_c:.1f} V/s",
        ok,
    ))
    preset = bool(extra.get("step_integral_preset", False))
    how = "with the integral preset" if preset else "∫e from 0"
    ss = [abs(g(f"vgsmc_step_{k}", "steady_state_error_nm")) for k in ("1um", "2p5um")]
    out.append(_claim(
        "Proposed steps: no steady-state error (Figs. 7, 8)",
        "none visible",
        f"|e_ss| = {ss[0]:.1f} nm (1 µm), {ss[1]:.1f} nm (2.5 µm) {how}; resolution "
        f"{q_nm:.2f} nm; criterion ≤ {STEP_ESS_MAX_NM:g} nm",
        bool(max(ss) <= STEP_ESS_MAX_NM),
    ))
    ov = [g(f"vgsmc_step_{k}", "overshoot_pct") for k in ("1um", "2p5um")]
    variants = []
    if "vgsmc_step_1um_shaped" in m:
        variants.append(f"shaped command {g('vgsmc_step_1um_shaped', 'overshoot_pct'):.1f} %")
    if "vgsmc_step_1um_nopreset" in m:
        variants.append(f"∫e from 0 {g('vgsmc_step_1um_nopreset', 'overshoot_pct'):.1f} %")
    out.append(_claim(
        "Proposed steps are critically damped (eq. 18, Figs. 7, 8)",
        "smooth, no overshoot",
        f"overshoot {ov[0]:.1f} % (1 µm), {ov[1]:.1f} % (2.5 µm) {how}"
        + (f" (1 µm: {', '.join(variants)})" if variants else "")
        + f"; criterion ≤ {STEP_OVERSHOOT_MAX_PCT:g} %",
        bool(max(ov) <= STEP_OVERSHOOT_MAX_PCT),
    ))
    rv, rc = g(v, "rms_error_nm"), g(c, "rms_error_nm")
    lag_v, lag_c = g(v, "tracking_lag_s"), g(c, "tracking_lag_s")
    ssc = [abs(g(f"smc_step_{k}", "steady_state_error_nm")) for k in ("1um", "2p5um")]
    out.append(_claim(
        "Conventional SMC (K = mean variable gain) shows tracking lag, bias and "
        "steady-state error (Figs. 9–12)",
        "poor tracking, lag, steady-state error",
        f"sine rms {rc:.1f} nm vs {rv:.1f} nm proposed; lag {1e3 * lag_c:.2f} ms vs "
        f"{1e3 * lag_v:.2f} ms; step |e_ss| {ssc[0]:.1f} / {ssc[1]:.1f} nm; criterion: rms "
        "20 % above the proposed",
        bool(rc > 1.2 * rv),
    ))
    r2 = g("smc2x_sine_1um_2hz", "rms_error_nm")
    out.append(_claim(
        "Doubling the fixed gain does not improve the conventional SMC (Sec. 4)",
        "no improvement at 2K",
        f"sine rms {r2:.1f} nm at 2K vs {rc:.1f} nm at K; criterion: 2K not 20 % better",
        bool(r2 > 0.8 * rc),
    ))
    return out


def _target(target: str, paper: str, measured: str, ok: bool) -> dict[str, Any]:
    return {"target": target, "paper": paper, "measured": measured,
            "met": "yes" if ok else "no"}


def _calibration(m: dict[str, dict[str, Any]], extra: dict[str, Any]) -> list[dict[str, Any]]:
    """What the paper reports of its rig, beside the virtual rig's numbers."""
    v = m["vgsmc_sine_1um_2hz"]
    fm = extra["friction_map"]
    ol = extra["open_loop_100mV"]
    km = _num(v, "K_mean_V")
    pos = _num(fm, "positive_threshold_V")
    neg = _num(fm, "negative_threshold_V")

    def vels(side: str) -> str:
        vs = fm.get(f"{side}_threshold_velocity_um_s") or []
        return ", ".join(f"{x:+.0f}" for x in vs) + " µm/s"

    umax, umin = _num(v, "u_max_V"), _num(v, "u_min_V")
    return [
        _target("Mean variable gain on the sine (Fig. 6)", "≈ 0.1 V", f"{km:.3f} V",
                bool(0.05 <= km <= 0.2)),
        _target("Positive breakaway level at low speed (Fig. 2)", "≈ +0.4 V",
                f"{pos:+.3f} V at {vels('positive')} (true law "
                f"{_num(fm, 'positive_threshold_true_V'):+.3f} V)", bool(abs(pos - 0.4) <= 0.1)),
        _target("Negative threshold smaller than the positive (Fig. 2)", "smaller magnitude",
                f"{neg:+.3f} V at {vels('negative')} (true law "
                f"{_num(fm, 'negative_threshold_true_V'):+.3f} V)", bool(abs(neg) < abs(pos))),
        _target("Control voltage on the 1 µm, 2 Hz sine (Fig. 5)", "+0.4 V / −0.3 V",
                f"{umax:+.3f} V / {umin:+.3f} V",
                bool(abs(umax - 0.4) <= 0.1 and abs(umin + 0.3) <= 0.1)),
        _target("Open loop under 100 mV: spring-like sub-µm displacement (Fig. 3)",
                "sub-micrometre, stays",
                f"{ol['final_displacement_um']:.3f} µm final, {ol['max_displacement_um']:.3f} "
                "µm peak", bool(0.0 < ol["final_displacement_um"] < 1.0)),
    ]


def _finding(finding: str, measured: str, ok: bool | None) -> dict[str, Any]:
    return {"finding": finding, "measured": measured,
            "holds": "yes" if ok else ("no" if ok is not None else "n/a")}


def _beyond(m: dict[str, dict[str, Any]], extra: dict[str, Any]) -> list[dict[str, Any]]:
    """The project's own findings (not claims of the paper)."""
    def g(name: str, key: str) -> float:
        return _num(m[name], key) if name in m else float("nan")

    out = []
    kl, kc = g("vgsmc_literal_sine_1um_2hz", "K_max_V"), g("vgsmc_sine_1um_2hz", "K_max_V")
    out.append(_finding(
        "Eq. (15) as printed (u and u_m of the same old sample) winds the gain up",
        f"K max {kl:.2f} V as printed vs {kc:.3f} V with the causal pairing",
        bool(kl > 5 * kc)))
    rc, r2 = g("smc_sine_1um_2hz", "rms_error_nm"), g("smc2x_sine_1um_2hz", "rms_error_nm")
    rm = extra.get("regime_map") or {}
    wins2, n2 = 0, 0
    for sw in (rm.get("sweeps") or {}).values():
        for a, b in zip(sw["runs"]["smc2x"]["rms_error_nm"], sw["runs"]["smc"]["rms_error_nm"],
                        strict=True):
            if a is not None and b is not None:
                n2 += 1
                wins2 += a < b
    out.append(_finding(
        "The conventional SMC is better at 2K than at K",
        f"sine rms {r2:.1f} nm at 2K vs {rc:.1f} nm at K on the realistic rig; 2K better at "
        f"{wins2} of {n2} regime-map points", bool(r2 < rc)))
    ov_p, ov_n = g("vgsmc_step_1um", "overshoot_pct"), g("vgsmc_step_1um_nopreset",
                                                          "overshoot_pct")
    ideal = extra.get("ideal_step_overshoot_pct", {})
    if extra.get("step_integral_preset"):
        out.append(_finding(
            "The step overshoot is the reaching phase: presetting ∫e (S = 0 at the step) "
            "removes it",
            f"1 µm overshoot {ov_p:.1f} % with the preset vs {ov_n:.1f} % with ∫e from 0; "
            f"an ideal frictionless plant with a perfect model: {ideal.get('K0', math.nan):.1f}"
            f" % at K = 0, {ideal.get('Kmean', math.nan):.1f} % at the study's K",
            bool(ov_p < ov_n)))
    a_s, a_b = g("vgsmc_sine_1um_2hz", "chatter_amplitude_V"), g("vgsmcbl_sine_1um_2hz",
                                                                 "chatter_amplitude_V")
    r_b, r_cb = g("vgsmcbl_sine_1um_2hz", "rms_error_nm"), g("smcbl_sine_1um_2hz",
                                                             "rms_error_nm")
    out.append(_finding(
        "A boundary layer removes the switching band; with it, VGSMC vs SMC at the same φ",
        f"band ±{1e3 * a_s:.1f} mV (sign) → ±{1e3 * a_b:.1f} mV (boundary layer); sine rms "
        f"{r_b:.1f} nm VGSMC vs {r_cb:.1f} nm SMC, both with φ", bool(a_b < a_s)))
    res = (extra.get("residual_disturbance") or {}).get("vgsmc_sine_1um_2hz")
    if res:
        km = g("vgsmc_sine_1um_2hz", "K_mean_V")
        out.append(_finding(
            "The residual disturbance |J̃θ̈ + F̃| the controller faced on the sine",
            f"rms {1e3 * res['rms_V']:.1f} mV, max {1e3 * res['max_V']:.1f} mV (friction "
            f"{1e3 * res['friction_rms_V']:.1f}, inertia {1e3 * res['inertia_rms_V']:.1f}, "
            f"gain {1e3 * res['gain_rms_V']:.1f} mV rms); mean K {1e3 * km:.1f} mV",
            None))
    for line in rm.get("headline", []):
        out.append(_finding("Regime map: " + line.split(":", 1)[0], line.split(":", 1)[-1]
                            .strip(), None))
    return out
