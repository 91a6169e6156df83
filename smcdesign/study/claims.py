"""The paper's claims, each beside the number the study measured for it.

:data:`CLAIMS` names the paper's claims; :func:`_claims` turns the metrics of
:func:`smcdesign.study.run.run_study` into the rows of the report's claim table (claim, what
the paper says, what was measured here, whether it was reproduced).
"""

from __future__ import annotations

from typing import Any

__all__ = ["CLAIMS"]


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
