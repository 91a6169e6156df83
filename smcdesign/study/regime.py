"""The regime map: where does the variable switching gain pay?

One operating point decides nothing: with a perfect model there is nothing for the variable
gain to track, with a bad one the fixed gain may be too small. :func:`run_regime_map` sweeps
the model error the controller faces, one error at a time, on the ideal rig (its friction is
the family the controller's model uses, every rig effect off, and the controller is told the
truth except for the swept error):

- ``friction_scale``: F̂ = factor × F (every force-like LuGre field scaled, so the model's
  friction force is exactly ``factor`` times the rig's at every state);
- ``inertia_ratio``: Ĵ / J;
- ``drift_amplitude``: the rig's slow friction drift (``[rig.effects] drift_amplitude``,
  relative to the friction level; the controller does not know it) — only when the rig
  has effects (:class:`smcdesign.rig.RigEffects`);

plus the realistic rig with the identified model (``realistic``). At every point five
controllers run the same short test (:data:`REGIME_DURATION` of the 1 µm, 2 Hz sine): the
proposed VGSMC (causal pairing), the conventional SMC at the mean of that variable gain (the
paper's rule) and at twice it, and the same pair with the same boundary layer φ (the SMC's K
the mean of the boundary-layer VGSMC's gain). Each run gives rms and max error [nm], lag [s],
mean K [V] and the chatter metrics of :func:`smcdesign.sim.chatter.chatter_metrics`.

The result is JSON-safe (``metrics.json["regime_map"]``); :func:`headline` turns it into one
sentence per sweep, generated from the numbers.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from smcdesign.rig.testbed import Testbed
from smcdesign.sim.chatter import chatter_metrics
from smcdesign.sim.metrics import max_abs_error, rms_error, tracking_lag
from smcdesign.sim.references import Sine

__all__ = [
    "REGIME_DURATION",
    "REGIME_CONTROLLERS",
    "SWEEPS",
    "run_regime_map",
    "headline",
    "true_inertia",
    "scaled_friction",
]

#: Duration of each regime run [s]: one period of the 2 Hz sine (two velocity reversals).
REGIME_DURATION = 0.5
#: The test every regime point runs: the paper's 1 µm, 2 Hz sine.
REGIME_REFERENCE = Sine(1e-6, 2.0)
#: Controllers at every point (the fixed-gain ones take K from the VGSMC of their pair).
REGIME_CONTROLLERS = ("vgsmc", "smc", "smc2x", "vgsmc_bl", "smc_bl")
#: Swept levels: at least five per sweep, the error-free level (1, 1, 0) in each.
SWEEPS: dict[str, tuple[float, ...]] = {
    # F̂/F from half to twice the true friction: the identification's Coulomb levels were
    # within ±15 % on the realistic rig, a hand estimate can be off by 2x
    "friction_scale": (0.5, 0.75, 1.0, 1.5, 2.0),
    # Ĵ/J: ±30 % spans an unknown payload of the order of the slide mass
    "inertia_ratio": (0.7, 0.85, 1.0, 1.15, 1.3),
    # drift relative to the friction level: lubricant temperature moves Coulomb friction by
    # of the order of 10-30 % over a working day
    "drift_amplitude": (0.0, 0.05, 0.1, 0.2, 0.4),
}
#: Period of the drift in the drift sweep, in run lengths (a quarter period per run).
DRIFT_PERIOD_RUNS = 4.0
#: What each sweep's level means (for tables and axes).
SWEEP_LABELS = {
    "friction_scale": "F̂ / F",
    "inertia_ratio": "Ĵ / J",
    "drift_amplitude": "drift / friction level",
}
#: Per-run metrics and their units.
REGIME_METRICS = {
    "rms_error_nm": "nm", "max_error_nm": "nm", "lag_s": "s", "K_mean_V": "V",
    "chatter_frequency_hz": "Hz", "chatter_amplitude_V": "V", "chatter_vibration_nm": "nm",
    "hf_error_nm": "nm", "tv_V_per_s": "V/s",
}
#: Force-like LuGre fields: scaling all of them scales the friction force at every state
#: (z is unchanged: dz/dt = v − |v| σ0 z / g(v) has σ0/g invariant).
_FORCE_FIELDS = ("sigma0", "sigma1", "sigma2", "fc", "fs", "fc_neg", "fs_neg", "sigma2_neg")


def true_inertia(tb: Testbed) -> float:
    """The rig's rigid-body inertia at the screw [kg·m²] (J_rot + (M1 + M2 + payload) l_p²)."""
    if hasattr(tb, "true_inertia"):
        return float(tb.true_inertia)
    m = tb.mech
    return float(m.j_rot + (m.m1 + m.m2) * m.lead**2)


def scaled_friction(params: Any, factor: float) -> Any:
    """LuGre parameters whose friction force is ``factor`` times that of ``params``."""
    if not (isinstance(factor, (int, float)) and math.isfinite(factor) and factor > 0):
        raise ValueError(f"friction scale factor must be a finite number > 0, got {factor!r}")
    changes = {k: factor * getattr(params, k) for k in _FORCE_FIELDS
               if getattr(params, k, None) is not None}
    return dataclasses.replace(params, **changes)


def _has_effects(tb: Testbed) -> bool:
    return any(f.name == "effects" for f in dataclasses.fields(tb))


def _ideal(tb: Testbed) -> Testbed:
    """The rig with every effect off and the controller told the truth."""
    if _has_effects(tb):
        from smcdesign.rig import RigEffects

        # the payload and gain error are effects too: the truth is the bare mechanics
        tb = dataclasses.replace(tb, effects=RigEffects.off())  # type: ignore[call-arg]
    return dataclasses.replace(tb.with_nominal(j_hat=true_inertia(tb), friction_hat=tb.friction),
                               k_u_hat=tb.mech.k_u)


def _condition(ideal: Testbed, sweep: str, level: float, duration: float) -> Testbed:
    if sweep == "friction_scale":
        return ideal.with_nominal(friction_hat=scaled_friction(ideal.friction, level))
    if sweep == "inertia_ratio":
        return ideal.with_nominal(j_hat=level * true_inertia(ideal))
    if sweep == "drift_amplitude":
        # the drift's period is compressed to 4 run lengths, so that within one short run
        # the friction level rises from 1 to 1 + level (a quarter period of the sine)
        eff = ideal.effects  # type: ignore[attr-defined]
        return dataclasses.replace(  # type: ignore[call-arg]
            ideal, effects=dataclasses.replace(eff, drift_amplitude=level,
                                               drift_period=DRIFT_PERIOD_RUNS * duration))
    raise ValueError(f"unknown sweep {sweep!r}; expected one of {sorted(SWEEPS)}")


def _run_metrics(res: Any) -> dict[str, float | None]:
    s = res.signals
    t = res.t[:-1]
    e = s["r"] - s["y"]
    ch = chatter_metrics(t, s["v_cmd"], e)
    out = {
        "rms_error_nm": 1e9 * rms_error(t, s["r"], s["y"]),
        "max_error_nm": 1e9 * max_abs_error(t, s["r"], s["y"]),
        "lag_s": tracking_lag(t, s["r"], s["y"]),
        "K_mean_V": float(np.mean(s["K"])) if "K" in s else math.nan,
        "chatter_frequency_hz": ch.frequency_hz,
        "chatter_amplitude_V": ch.amplitude_V,
        "chatter_vibration_nm": ch.vibration_nm,
        "hf_error_nm": ch.hf_error_nm,
        "tv_V_per_s": ch.tv_V_per_s,
    }
    return {k: (None if not math.isfinite(v) else float(v)) for k, v in out.items()}


def _point(tb: Testbed, duration: float, phi: float) -> dict[str, dict[str, float | None]]:
    """The five controllers at one regime point."""
    ref = REGIME_REFERENCE
    out: dict[str, dict[str, float | None]] = {}
    for suffix, bl in (("", None), ("_bl", phi)):
        vg = tb.run(tb.smc(gain="variable", pairing="causal", phi=bl), ref, duration)
        if not suffix:
            first = vg
        out[f"vgsmc{suffix}"] = _run_metrics(vg)
        K = float(np.mean(vg.signals["K"]))
        out[f"smc{suffix}"] = _run_metrics(tb.run(tb.smc(gain="fixed", K=K, phi=bl), ref,
                                                  duration))
        if not suffix:
            out["smc2x"] = _run_metrics(tb.run(tb.smc(gain="fixed", K=2 * K), ref, duration))
    try:  # the model error this point's VGSMC faced, |J̃θ̈ + F̃| [V]
        from smcdesign.rig import residual_disturbance

        res = residual_disturbance(tb, tb.nominal_plant(), first)
        out["residual"] = {"rms_V": res["rms_V"], "max_V": res["max_V"]}
    except ImportError:  # pragma: no cover - a rig module without it
        pass
    return out


def run_regime_map(testbed: Testbed, *, realistic: Testbed | None = None,
                   duration: float = REGIME_DURATION, phi: float = 0.05,
                   sweeps: Mapping[str, Sequence[float]] | None = None,
                   progress: Callable[[int, int], None] | None = None) -> dict[str, Any]:
    """Sweep the controller's model error and run the five controllers at every point.

    Parameters
    ----------
    testbed : Testbed
        The rig; the sweeps run on its ideal version (effects off, controller told the truth
        except for the swept error).
    realistic : Testbed, optional
        The realistic rig with the model the controllers were actually given (identified);
        one more point, ``"realistic"``.
    duration : float
        Length of every run [s] (default :data:`REGIME_DURATION`).
    phi : float
        Boundary layer of the ``*_bl`` pair [rad/s].
    sweeps : dict, optional
        Sweep name → levels (default :data:`SWEEPS`); ``drift_amplitude`` is skipped on a rig
        without effects.
    progress : callable, optional
        Called as ``progress(i, n)`` after each point.

    Returns
    -------
    dict
        JSON-safe: ``duration_s``, ``reference``, ``boundary_layer_rad_per_s``,
        ``controllers``, ``sweeps`` (name → ``levels``, ``label``, ``runs``: controller →
        metric → list over levels), ``realistic`` (controller → metrics), ``skipped``,
        ``headline`` (one sentence per sweep) and ``wall_time_s``.
    """
    t0 = time.perf_counter()
    sw = dict(SWEEPS if sweeps is None else sweeps)
    skipped: list[str] = []
    if "drift_amplitude" in sw and not _has_effects(testbed):
        skipped.append("drift_amplitude: the rig has no [rig.effects]")
        del sw["drift_amplitude"]
    for name, levels in sw.items():
        if name not in SWEEP_LABELS:
            raise ValueError(f"unknown sweep {name!r}; expected one of {sorted(SWEEP_LABELS)}")
        if len(levels) < 1:
            raise ValueError(f"sweep {name!r} needs at least one level")
    ideal = _ideal(testbed)
    n_total = sum(len(v) for v in sw.values()) + (realistic is not None)
    done = 0
    cache: dict[tuple[str, float], dict[str, Any]] = {}  # the error-free point, run once
    doc_sweeps: dict[str, Any] = {}
    for name, levels in sw.items():
        runs: dict[str, dict[str, list[float | None]]] = {
            c: {m: [] for m in REGIME_METRICS} for c in REGIME_CONTROLLERS}
        residual: list[float | None] = []
        for level in levels:
            tb = _condition(ideal, name, float(level), duration)
            free = (name == "drift_amplitude" and level == 0.0) or (
                name != "drift_amplitude" and level == 1.0)
            key = ("error-free", 0.0) if free else (name, float(level))
            if key not in cache:
                cache[key] = _point(tb, duration, phi)
            point = cache[key]
            for c in REGIME_CONTROLLERS:
                for m in REGIME_METRICS:
                    runs[c][m].append(point[c][m])
            residual.append(point.get("residual", {}).get("rms_V"))
            done += 1
            if progress is not None:
                progress(done, n_total)
        doc_sweeps[name] = {"levels": [float(v) for v in levels], "label": SWEEP_LABELS[name],
                            "runs": runs, "residual_rms_V": residual}
    doc: dict[str, Any] = {
        "duration_s": float(duration),
        "reference": {"kind": "sine", "amplitude_m": REGIME_REFERENCE.amplitude,
                      "frequency_hz": REGIME_REFERENCE.frequency_hz},
        "boundary_layer_rad_per_s": float(phi),
        "controllers": list(REGIME_CONTROLLERS),
        "sweeps": doc_sweeps,
        "realistic": None,
        "skipped": skipped,
    }
    if realistic is not None:
        doc["realistic"] = _point(realistic, duration, phi)
        done += 1
        if progress is not None:
            progress(done, n_total)
    doc["headline"] = headline(doc)
    doc["wall_time_s"] = time.perf_counter() - t0
    return doc


def _ratio(a: float | None, b: float | None) -> float:
    if a is None or b is None or b == 0:
        return math.nan
    return a / b


def _levels_text(levels: Sequence[float]) -> str:
    return ", ".join(f"{v:g}" for v in levels) if levels else "none"


def headline(doc: dict[str, Any]) -> list[str]:
    """One sentence per sweep (and the realistic rig): where VGSMC beats SMC at the mean gain.

    "Beats" is a lower rms error on the same test, compared within the pure-sign pair and
    within the boundary-layer pair; the sentence also says how 2K does against K.
    """
    lines = []
    for name, sw in doc["sweeps"].items():
        lv = sw["levels"]
        r = sw["runs"]
        ratio = [_ratio(a, b) for a, b in zip(r["vgsmc"]["rms_error_nm"],
                                              r["smc"]["rms_error_nm"], strict=True)]
        ratio_bl = [_ratio(a, b) for a, b in zip(r["vgsmc_bl"]["rms_error_nm"],
                                                 r["smc_bl"]["rms_error_nm"], strict=True)]
        r2 = [_ratio(a, b) for a, b in zip(r["smc2x"]["rms_error_nm"],
                                           r["smc"]["rms_error_nm"], strict=True)]
        wins = [v for v, q in zip(lv, ratio, strict=True) if q < 1]
        wins_bl = [v for v, q in zip(lv, ratio_bl, strict=True) if q < 1]
        fin = [q for q in ratio if math.isfinite(q)]
        span = (f"rms VGSMC/SMC {min(fin):.2f}–{max(fin):.2f}" if fin else "no finite ratio")
        better2 = sum(q < 1 for q in r2 if math.isfinite(q))
        lines.append(
            f"{name} ({sw['label']} = {_levels_text(lv)}): VGSMC beats SMC at the mean gain "
            f"at {_levels_text(wins)} ({span}); with the boundary layer at "
            f"{_levels_text(wins_bl)}; 2K beats K at {better2} of {len(lv)} levels."
        )
    real = doc.get("realistic")
    if real:
        q = _ratio(real["vgsmc"]["rms_error_nm"], real["smc"]["rms_error_nm"])
        qb = _ratio(real["vgsmc_bl"]["rms_error_nm"], real["smc_bl"]["rms_error_nm"])
        lines.append(
            f"realistic rig (identified model): rms VGSMC/SMC {q:.2f} with sign switching, "
            f"{qb:.2f} with the boundary layer "
            f"({'VGSMC' if q < 1 else 'SMC'} better with sign switching)."
        )
    return lines
