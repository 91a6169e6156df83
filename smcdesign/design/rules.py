"""Design rules for the surface weight λ, the margin η and the boundary layer φ.

* **Surface weight λ** (:func:`choose_lambda`), documented rule::

      λ = min(ω_flex / k_flex, λT_max / T),   k_flex = 5, λT_max = 0.05 by default.

  The error dynamics (s+λ)² roll off at 40 dB/decade above λ, so k_flex = 5 keeps the loop
  gain at the flexure mode ω_flex ≈ 28 dB below its value at λ (the flexure is lightly
  damped, ζ ≈ 0.002, and the slide is not collocated with the motor). The ZOH and the
  one-sample computation delay cost a phase lag of ≈ 1.5 ωT; at the surface crossover
  ω ≈ 2λ the rule λT ≤ 0.05 keeps it below 9°. With Table 1 and 5 kHz: ω_flex/5 =
  158 rad/s, 0.05/T = 250 rad/s, so λ = 158 rad/s (flexure bound).
* **η** (:func:`choose_eta`): η ≥ |S(0)|/(K_u t_r) so that the reaching time |S(0)|/η is at
  most t_r for the initial surface value of the references, and η ≥ η_min (noise,
  quantization and sampling effects that the model does not bound).
* **η and K from measured data** (:func:`gains_from_data`): from a logged run's command u and
  model command u_m [V], d = u − u_m estimates J̃θ̈ + F̃ (eq. 13). The variable gain
  K[k] = |d[k−1]| + η dominates |d[k]| when η covers the one-sample growth of |d|, so
  η = the ``eta_quantile`` quantile of |d[k]| − |d[k−1]| (default 0.95: K[k] ≥ |d[k]| at
  95 % of the samples), and the baseline's fixed K = mean of the variable gain these data
  give, mean|d| + η (the paper's comparison).
* **Boundary layer φ** (:func:`choose_phi`): the smallest candidate φ (largest layer gain
  K/(Ĵφ), strongest integral action) for which the linearised sampled-data loop
  (:func:`smcdesign.analysis.loops.discrete_loop`) is stable with gain and phase margins at
  least ``gm_min_db`` / ``pm_min_deg`` for the frozen gain at both ends of [η, K_fixed].

:func:`with_inertia` changes the effective inertia of the mechanics (lumped in J_rot).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from smcdesign.analysis.loops import DiscreteLoop, discrete_loop
from smcdesign.controllers.smc import SMCParams
from smcdesign.design.bounds import _finite
from smcdesign.plants.ballscrew import BallScrewParams, PlantModel
from smcdesign.sim.references import Reference

__all__ = [
    "LambdaChoice",
    "choose_lambda",
    "EtaChoice",
    "choose_eta",
    "PhiChoice",
    "choose_phi",
    "GainsFromData",
    "gains_from_data",
    "with_inertia",
]

@dataclass(frozen=True)
class LambdaChoice:
    """λ from the flexure and sampling rule (module docstring).

    Attributes
    ----------
    lam : float
        Chosen λ [1/s].
    flexure_limit, sample_limit : float
        ω_flex/k_flex and λT_max/T [1/s].
    omega_flex : float
        Flexure (lowest elastic) mode of the nominal plant [rad/s].
    binding : str
        ``"flexure"``, ``"sampling"`` or ``"override"``.
    """

    lam: float
    flexure_limit: float
    sample_limit: float
    omega_flex: float
    binding: str

    def to_dict(self) -> dict[str, Any]:
        """Plain dict."""
        return dataclasses.asdict(self)


def choose_lambda(
    plant: PlantModel,
    T: float,
    *,
    k_flex: float = 5.0,
    lambda_T_max: float = 0.05,
    override: float | None = None,
) -> LambdaChoice:
    """λ = min(ω_flex/k_flex, λT_max/T) (or ``override``), ω_flex from ``plant.modes()``."""
    T = _finite("T", T, "s", positive=True)
    k_flex = _finite("k_flex", k_flex, "-", positive=True)
    lambda_T_max = _finite("lambda_T_max", lambda_T_max, "-", positive=True)
    modes = plant.modes()
    w_flex = 2 * math.pi * float(modes.frequency_hz[0]) if modes.frequency_hz.size else math.inf
    flex_lim = w_flex / k_flex
    samp_lim = lambda_T_max / T
    if override is not None:
        lam = _finite("lambda", override, "1/s", positive=True)
        binding = "override"
    elif flex_lim <= samp_lim:
        lam, binding = flex_lim, "flexure"
    else:
        lam, binding = samp_lim, "sampling"
    return LambdaChoice(lam=float(lam), flexure_limit=float(flex_lim),
                        sample_limit=float(samp_lim), omega_flex=float(w_flex), binding=binding)


@dataclass(frozen=True)
class EtaChoice:
    """η from the reaching-time rule. ``S0`` [N·m·s], ``eta`` [V], ``reach_time`` [s]."""

    eta: float
    S0: float
    reach_time: float
    eta_min: float
    binding: str

    def to_dict(self) -> dict[str, Any]:
        """Plain dict."""
        return dataclasses.asdict(self)


def choose_eta(
    references: Sequence[Reference],
    *,
    j_hat: float,
    lam: float,
    lead: float,
    k_u: float,
    reach_time: float,
    eta_min: float,
) -> EtaChoice:
    """η = max(η_min, |S(0)|/(K_u t_r)), S(0) = Ĵ (ė(0) + 2λ e(0)) for a start from rest."""
    reach_time = _finite("reach_time", reach_time, "s", positive=True)
    eta_min = _finite("eta_min", eta_min, "V", nonneg=True)
    s0 = 0.0
    for ref in references:
        r, rd, _ = ref.evaluate(np.array([0.0]))
        e0 = float(np.ravel(r)[0]) / lead
        ed0 = float(np.ravel(rd)[0]) / lead
        s0 = max(s0, abs(j_hat * (ed0 + 2 * lam * e0)))
    eta_reach = s0 / (k_u * reach_time)
    if eta_reach > eta_min:
        return EtaChoice(eta=eta_reach, S0=s0, reach_time=reach_time, eta_min=eta_min,
                         binding="reach_time")
    return EtaChoice(eta=eta_min, S0=s0, reach_time=reach_time, eta_min=eta_min,
                     binding="eta_min")


@dataclass(frozen=True)
class GainsFromData:
    """η and the baseline's fixed K from a measured |u − u_m| distribution
    (:func:`gains_from_data`).

    Attributes
    ----------
    eta : float
        Reaching margin η [V]: the ``eta_quantile`` quantile of the one-sample growth
        |d[k]| − |d[k−1]| (at least ``eta_min``).
    K : float
        Fixed switching gain of the baseline [V]: mean|d| + η, the mean of the variable gain
        K = |d| + η on these data.
    mean_abs, median_abs, p95_abs, max_abs : float
        Statistics of |d| = |u − u_m| [V].
    eta_quantile : float
        The quantile used [-].
    coverage : float
        Fraction of samples with |d[k−1]| + η ≥ |d[k]| [-] (≥ ``eta_quantile`` unless
        ``eta_min`` or the floor at 0 binds).
    n : int
        Number of samples used.
    binding : str
        ``"quantile"``, ``"eta_min"``.
    """

    eta: float
    K: float
    mean_abs: float
    median_abs: float
    p95_abs: float
    max_abs: float
    eta_quantile: float
    coverage: float
    n: int
    binding: str

    def to_dict(self) -> dict[str, Any]:
        """Plain dict."""
        return dataclasses.asdict(self)


def gains_from_data(u: Any, u_m: Any, *, eta_quantile: float = 0.95, eta_min: float = 0.0,
                    start: int = 0) -> GainsFromData:
    """η and the fixed K of the baseline from a measured |u − u_m| distribution.

    The rule (module docstring): with d[k] = u[k] − u_m[k] [V], the estimate of J̃θ̈ + F̃
    that the variable gain K[k] = |d[k−1]| + η uses (eqs. 13–16),

    * η = max(``eta_min``, q-quantile of |d[k]| − |d[k−1]|), q = ``eta_quantile``: the
      margin by which the one-sample-old gain must exceed the disturbance's growth, so that
      K[k] ≥ |d[k]| at a fraction q of the samples (the reaching condition S Ṡ < 0 held
      that often);
    * K = mean(|d|) + η: the mean of the variable gain these data give, the fixed gain the
      paper compares against.

    Parameters
    ----------
    u, u_m : array_like
        Command and model command u_m = (Ĵθ̈ + F̂)/K̂_u [V], one value per sample, the pairs
        as the controller forms them (e.g. ``v_cmd`` and ``u_m`` of a logged run with the
        causal pairing, or a drive's own log).
    eta_quantile : float
        q in (0, 1).
    eta_min : float
        Floor of η [V] (>= 0).
    start : int
        Samples to skip at the start (initial transient), >= 0.

    Returns
    -------
    GainsFromData

    Raises
    ------
    DataError
        ``u`` or ``u_m`` not 1-D, of different lengths, non-finite (naming the field and the
        first bad index), or fewer than 10 samples after ``start``; bad ``eta_quantile``,
        ``eta_min`` or ``start``.

    Examples
    --------
    A constant 50 mV model error never grows, so η = 0 and K = 50 mV; one that alternates
    between 0 and 0.1 V grows by 0.1 V at every other sample:

    >>> g = gains_from_data([0.05] * 20, [0.0] * 20)
    >>> round(g.eta, 12), round(g.K, 12)
    (0.0, 0.05)
    >>> g = gains_from_data([0.0, 0.1] * 10, [0.0] * 20, eta_quantile=0.5)
    >>> round(g.eta, 12), round(g.K, 12)
    (0.1, 0.15)
    """
    from smcdesign.errors import DataError

    arrays = {}
    for name, val in (("u", u), ("u_m", u_m)):
        try:
            a = np.asarray(val, dtype=float)
        except (TypeError, ValueError):
            raise DataError(f"{name} must be an array of numbers [V], got {val!r}") from None
        if a.ndim != 1:
            raise DataError(f"{name} must be 1-D (one value per sample), got shape {a.shape}")
        bad = np.flatnonzero(~np.isfinite(a))
        if bad.size:
            raise DataError(f"{name}[{bad[0]}] is not finite ({a[bad[0]]!r}) [V]")
        arrays[name] = a
    if arrays["u"].size != arrays["u_m"].size:
        raise DataError(f"u and u_m must have the same length, got {arrays['u'].size} and "
                        f"{arrays['u_m'].size} samples")
    if isinstance(start, bool) or not isinstance(start, (int, np.integer)) or start < 0:
        raise DataError(f"start must be an integer >= 0 [samples], got {start!r}")
    if isinstance(eta_quantile, bool) or not isinstance(eta_quantile, (int, float)) \
            or not 0.0 < float(eta_quantile) < 1.0:
        raise DataError(f"eta_quantile must be in (0, 1) [-], got {eta_quantile!r}")
    if isinstance(eta_min, bool) or not isinstance(eta_min, (int, float)) \
            or not math.isfinite(eta_min) or eta_min < 0:
        raise DataError(f"eta_min must be a finite number >= 0 [V], got {eta_min!r}")
    d = np.abs(arrays["u"] - arrays["u_m"])[int(start):]
    if d.size < 10:
        raise DataError(f"gains_from_data needs at least 10 samples after start = {start}, "
                        f"got {d.size}")
    growth = d[1:] - d[:-1]
    q_eta = max(0.0, float(np.quantile(growth, float(eta_quantile))))
    eta = max(float(eta_min), q_eta)
    binding = "quantile" if q_eta >= float(eta_min) else "eta_min"
    return GainsFromData(
        eta=eta, K=float(np.mean(d)) + eta, mean_abs=float(np.mean(d)),
        median_abs=float(np.median(d)), p95_abs=float(np.quantile(d, 0.95)),
        max_abs=float(np.max(d)), eta_quantile=float(eta_quantile),
        coverage=float(np.mean(d[:-1] + eta >= d[1:])), n=int(d.size), binding=binding,
    )


@dataclass(frozen=True)
class PhiChoice:
    """φ from the margin rule (module docstring).

    Attributes
    ----------
    phi : float
        Chosen φ [rad/s].
    meets_spec : bool
        False if no candidate met the margins (then the largest candidate is returned).
    loops : dict
        ``"K_high"`` / ``"K_low"``: :class:`~smcdesign.analysis.loops.DiscreteLoop` at the
        chosen φ with the frozen gain at K_fixed and η.
    rejected : list of (φ, reason)
    """

    phi: float
    meets_spec: bool
    gm_min_db: float
    pm_min_deg: float
    K_high: float
    K_low: float
    loops: dict[str, DiscreteLoop]
    rejected: list[tuple[float, str]]

    def to_dict(self) -> dict[str, Any]:
        """Plain dict."""
        return {
            "phi_rad_s": self.phi,
            "meets_spec": self.meets_spec,
            "gm_min_db": self.gm_min_db,
            "pm_min_deg": self.pm_min_deg,
            "K_high_V": self.K_high,
            "K_low_V": self.K_low,
            "loops": {k: {"max_pole_modulus": v.max_pole_modulus,
                          "margins": None if v.margins is None else v.margins.to_dict()}
                      for k, v in self.loops.items()},
            "rejected": [[p, r] for p, r in self.rejected],
        }


def _margin_ok(dl: DiscreteLoop, gm_min: float, pm_min: float) -> str | None:
    if not dl.stable:
        return f"unstable (max |z| = {dl.max_pole_modulus:.6f})"
    m = dl.margins
    assert m is not None
    if m.gain_margin_db < gm_min:
        return f"gain margin {m.gain_margin_db:.2f} dB < {gm_min:g} dB"
    if m.phase_margin_deg < pm_min:
        return f"phase margin {m.phase_margin_deg:.1f} deg < {pm_min:g} deg"
    return None


def choose_phi(
    plant: PlantModel,
    params: SMCParams,
    *,
    K_high: float,
    K_low: float,
    candidates: Sequence[float],
    gm_min_db: float = 3.0,
    pm_min_deg: float = 30.0,
) -> PhiChoice:
    """Smallest φ in ``candidates`` meeting the margins at K = K_high and K = K_low [V].

    ``plant`` is the model the design trusts (the nominal plant).
    """
    cands = sorted(_finite("phi candidate", float(c), "rad/s", positive=True)
                   for c in candidates)
    if not cands:
        raise ValueError("candidates must contain at least one phi [rad/s]")
    rejected: list[tuple[float, str]] = []
    loops: dict[str, DiscreteLoop] = {}
    for phi in cands:
        p = dataclasses.replace(params, phi=phi)
        reason = None
        loops = {}
        for key, kv in (("K_high", K_high), ("K_low", K_low)):
            dl = discrete_loop(plant, p, K=kv, with_margins=False)
            if dl.stable:
                dl = discrete_loop(plant, p, K=kv)
            loops[key] = dl
            reason = _margin_ok(dl, gm_min_db, pm_min_deg)
            if reason:
                reason = f"{key}={kv:.4g} V: {reason}"
                break
        if reason is None:
            return PhiChoice(phi=phi, meets_spec=True, gm_min_db=gm_min_db,
                             pm_min_deg=pm_min_deg, K_high=K_high, K_low=K_low, loops=loops,
                             rejected=rejected)
        rejected.append((phi, reason))
    phi = cands[-1]
    p = dataclasses.replace(params, phi=phi)
    loops = {k: discrete_loop(plant, p, K=kv) for k, kv in (("K_high", K_high),
                                                            ("K_low", K_low))}
    return PhiChoice(phi=phi, meets_spec=False, gm_min_db=gm_min_db, pm_min_deg=pm_min_deg,
                     K_high=K_high, K_low=K_low, loops=loops, rejected=rejected)


def with_inertia(mech: BallScrewParams, inertia: float) -> BallScrewParams:
    """Mechanics with effective inertia ``inertia`` [kg·m²], the change lumped in J_rot.

    J = J_rot + (M1 + M2) l_p², so J_rot' = inertia − (M1 + M2) l_p² must be > 0.
    """
    inertia = _finite("inertia", inertia, "kg·m²", positive=True)
    j_rot = inertia - (mech.m1 + mech.m2) * mech.lead**2
    if j_rot <= 0:
        raise ValueError(
            f"inertia {inertia:.4g} kg·m² is below the slide's reflected inertia "
            f"(M1 + M2) l_p² = {(mech.m1 + mech.m2) * mech.lead**2:.4g} kg·m²"
        )
    return dataclasses.replace(mech, j_rot=j_rot)
