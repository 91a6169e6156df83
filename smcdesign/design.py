"""Robust design of the variable-gain sliding mode controller.

* **Switching gain** (:func:`switching_gain_bound`): the sliding condition S Ṡ ≤ −η|S| needs
  K ≥ sup |J̃ θ̈ + F̃| + η (paper eqs. 13–16) with J̃ = J − Ĵ and F̃ = F − F̂. The supremum is
  taken over an uncertainty box (inertia factor, LuGre parameter ranges) and a set of
  references, with θ̈ ≈ θ̈d, θ̇ ≈ θ̇d and the friction error evaluated on the steady-state
  (sliding) LuGre map F_ss(v) = sign(v) g(v) + σ2 v. For fixed v, F_ss is monotone in every
  parameter (fc, fs, vs, σ2 and their negative-side twins) and Δ is affine in J, so the
  supremum over the box is attained at its vertices: all 2^m vertices are enumerated. The
  result is also the *fixed-K equivalent* of the variable gain (the fixed gain that
  guarantees the same sliding condition). Transients at velocity reversals (presliding) are
  not in the static map; η and the simulations cover them.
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
* **Boundary layer φ** (:func:`choose_phi`): the smallest candidate φ (largest layer gain
  K/(Ĵφ), strongest integral action) for which the linearised sampled-data loop
  (:func:`smcdesign.analysis.discrete_loop`) is stable with gain and phase margins at least
  ``gm_min_db`` / ``pm_min_deg`` for the frozen gain at both ends of [η, K_fixed].
* **Robust stability certificate** (:func:`robust_certificate`): a common quadratic
  Lyapunov function of the linearised discrete closed loop over a grid on the box of
  (inertia, σ0): P ≻ 0 with A_iᵀ P A_i − P ≺ 0 at every grid point (an LMI, cvxpy with
  CLARABEL, SCS as fallback), posed in a common diagonal state scaling (the physical
  states mix metres and radians and span ~10 decades) and refined by a short sequence of
  SDPs because the Lyapunov matrix of this loop has a condition number ~1e6–1e7 (details
  in :func:`robust_certificate`). The result is verified without the solver
  (‖M A_i M⁻¹‖₂ < 1 with P = MᵀM). A_i depends nonlinearly on (J, σ0) (through the matrix
  exponential), so the certificate is exact at the points checked; use ``grid > 2`` to
  check interior points. On failure the offending point is named (an unstable vertex
  first; otherwise the point with the largest Lyapunov increase when the SDPs stall).

The study configuration (:func:`load_study`, bundled default ``smcdesign/data/study.toml``)
collects the plant, true and nominal friction, instruments, design rules, uncertainty box
and the gain-table grid; :func:`design_point` applies the rules at one operating condition
and :func:`gain_table` over the grid (with short ClosedLoop simulations).
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
import math
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, cast

import numpy as np
from numpy.typing import NDArray

from smcdesign import __version__
from smcdesign._validate import real
from smcdesign.analysis import DiscreteLoop, discrete_loop
from smcdesign.controllers.estimation import KalmanEstimator, design_kalman
from smcdesign.controllers.smc import SlidingModeController, SMCParams
from smcdesign.errors import ConfigError
from smcdesign.friction import LuGreParams
from smcdesign.loop import ClosedLoop, Instruments
from smcdesign.plant import BallScrewParams, PlantModel, two_mass_model
from smcdesign.references import Reference, Sine

__all__ = [
    "UncertaintySet",
    "GainBound",
    "switching_gain_bound",
    "LambdaChoice",
    "choose_lambda",
    "EtaChoice",
    "choose_eta",
    "PhiChoice",
    "choose_phi",
    "with_inertia",
    "RobustCertificate",
    "robust_certificate",
    "DesignRules",
    "ControllerConfig",
    "AnalysisConfig",
    "GridConfig",
    "StudyConfig",
    "load_study",
    "DEFAULT_STUDY",
    "parameter_hash",
    "DesignPoint",
    "design_point",
    "GainRow",
    "GainTable",
    "gain_table",
]

FloatArray = NDArray[np.float64]

#: Path of the bundled default study configuration.
DEFAULT_STUDY = Path(__file__).with_name("data") / "study.toml"

#: LuGre fields that enter the steady-state friction map (the gain bound).
_STATIC_FIELDS = ("fc", "fs", "vs", "sigma2", "fc_neg", "fs_neg", "vs_neg", "sigma2_neg")
_FRICTION_FIELDS = ("sigma0", "sigma1") + _STATIC_FIELDS


def _finite(name: str, value: Any, unit: str, *, positive: bool = False,
            nonneg: bool = False) -> float:
    return real(name, value, unit, minimum=0.0 if positive or nonneg else None, strict=positive)


def _range(name: str, value: Any, unit: str) -> tuple[float, float]:
    if not isinstance(value, (list, tuple)) or len(value) != 2:
        raise ValueError(f"{name} must be a [low, high] pair [{unit}], got {value!r}")
    lo = _finite(f"{name}[0]", value[0], unit, nonneg=True)
    hi = _finite(f"{name}[1]", value[1], unit, nonneg=True)
    if lo > hi:
        raise ValueError(f"{name} must have low <= high [{unit}], got {value!r}")
    return lo, hi


# ---------------------------------------------------------------------------------------
# uncertainty and the switching-gain bound
# ---------------------------------------------------------------------------------------
@dataclass(frozen=True)
class UncertaintySet:
    """Box of plant uncertainty around the nominal model.

    Parameters
    ----------
    inertia_factor : (float, float)
        Range of J/Ĵ [-] (true effective inertia over the nominal one).
    friction : mapping of str -> (float, float)
        Ranges of LuGre fields (torque units: N·m, N·m/rad, N·m·s/rad, rad/s). Fields not
        listed are known exactly (equal to the nominal). A negative-side field (``fc_neg``
        ...) without a range follows its positive-side twin at each vertex when the nominal
        model is symmetric in it (list both for direction-biased friction).
    """

    inertia_factor: tuple[float, float] = (1.0, 1.0)
    friction: Mapping[str, tuple[float, float]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        lo, hi = _range("inertia_factor", self.inertia_factor, "-")
        if lo <= 0:
            raise ValueError(f"inertia_factor must be > 0 [-], got {self.inertia_factor!r}")
        object.__setattr__(self, "inertia_factor", (lo, hi))
        clean: dict[str, tuple[float, float]] = {}
        for k, v in dict(self.friction).items():
            if k not in _FRICTION_FIELDS:
                raise ValueError(
                    f"unknown friction uncertainty field {k!r}; expected one of "
                    f"{', '.join(_FRICTION_FIELDS)}"
                )
            clean[k] = _range(k, v, "torque units")
        object.__setattr__(self, "friction", clean)

    def range_of(self, name: str, nominal: LuGreParams) -> tuple[float, float]:
        """Range of a LuGre field (the nominal value if not uncertain)."""
        if name in self.friction:
            return self.friction[name]
        val = {
            "fc_neg": nominal.fc_negative,
            "fs_neg": nominal.fs_negative,
            "vs_neg": nominal.vs_negative,
            "sigma2_neg": nominal.sigma2_negative,
        }.get(name, getattr(nominal, name, None))
        return float(val), float(val)  # type: ignore[arg-type]

    def to_dict(self) -> dict[str, Any]:
        """Plain dict."""
        return {
            "inertia_factor": list(self.inertia_factor),
            "friction": {k: list(v) for k, v in self.friction.items()},
        }


def _static_friction(v: FloatArray, p: Mapping[str, FloatArray]) -> FloatArray:
    """F_ss(v) for parameter arrays (broadcast): sign(v) g(v) + σ2 v, sides separate."""
    gp = p["fc"] + (p["fs"] - p["fc"]) * np.exp(-((v / p["vs"]) ** 2))
    gn = p["fc_neg"] + (p["fs_neg"] - p["fc_neg"]) * np.exp(-((v / p["vs_neg"]) ** 2))
    pos = gp + p["sigma2"] * v
    neg = -gn + p["sigma2_neg"] * v
    return np.where(v > 0, pos, np.where(v < 0, neg, 0.0))


def _nominal_static(nominal: LuGreParams) -> dict[str, float]:
    return {
        "fc": nominal.fc, "fs": nominal.fs, "vs": nominal.vs, "sigma2": nominal.sigma2,
        "fc_neg": nominal.fc_negative, "fs_neg": nominal.fs_negative,
        "vs_neg": nominal.vs_negative, "sigma2_neg": nominal.sigma2_negative,
    }


@dataclass(frozen=True)
class GainBound:
    """Result of :func:`switching_gain_bound`.

    Attributes
    ----------
    delta_max : float
        sup |J̃θ̈ + F̃| over the box and the references [N·m].
    eta : float
        η [V].
    k_u : float
        Nominal torque gain [N·m/V].
    inertia_part, friction_part : float
        sup |J̃θ̈| and sup |F̃| separately [N·m].
    worst : dict
        The maximising vertex (``J_factor`` and friction fields), reference index, time [s],
        θ̇d [rad/s] and θ̈d [rad/s²].
    n_vertices : int
        Number of vertices enumerated.
    """

    delta_max: float
    eta: float
    k_u: float
    inertia_part: float
    friction_part: float
    worst: dict[str, float]
    n_vertices: int

    @property
    def K_torque(self) -> float:
        """Required switching gain Δ_max + η K_u [N·m]."""
        return self.delta_max + self.eta * self.k_u

    @property
    def K(self) -> float:
        """Required switching gain (fixed-K equivalent) [V]."""
        return self.K_torque / self.k_u

    def to_dict(self) -> dict[str, Any]:
        """Plain dict."""
        return {
            "delta_max_Nm": self.delta_max,
            "inertia_part_Nm": self.inertia_part,
            "friction_part_Nm": self.friction_part,
            "eta_V": self.eta,
            "K_Nm": self.K_torque,
            "K_V": self.K,
            "n_vertices": self.n_vertices,
            "worst": dict(self.worst),
        }


def switching_gain_bound(
    j_hat: float,
    nominal: LuGreParams,
    uncertainty: UncertaintySet,
    references: Sequence[Reference],
    *,
    lead: float,
    k_u: float,
    eta: float,
    t_final: float,
    T: float = 2e-4,
) -> GainBound:
    """K ≥ sup |J̃θ̈d + F̃(θ̇d)| + η over the box and the references (module docstring).

    Parameters
    ----------
    j_hat : float
        Nominal inertia Ĵ [kg·m²].
    nominal : LuGreParams
        Friction model of the observer F̂ (torque units).
    uncertainty : UncertaintySet
        Inertia-factor and friction ranges.
    references : sequence of Reference
        Slide references [m]; sampled every ``T`` over [0, t_final].
    lead, k_u : float
        Lead [m/rad] (slide → screw) and nominal torque gain [N·m/V].
    eta : float
        η [V].
    t_final, T : float
        Duration and sampling of the reference evaluation [s].
    """
    j_hat = _finite("j_hat", j_hat, "kg·m²", positive=True)
    lead = _finite("lead", lead, "m/rad", positive=True)
    k_u = _finite("k_u", k_u, "N·m/V", positive=True)
    eta = _finite("eta", eta, "V", nonneg=True)
    t_final = _finite("t_final", t_final, "s", positive=True)
    T = _finite("T", T, "s", positive=True)
    if not references:
        raise ValueError("references must contain at least one reference")
    t = np.arange(0.0, t_final + 0.5 * T, T)
    vel, acc, ref_idx = [], [], []
    for i, ref in enumerate(references):
        _, rd, rdd = ref.evaluate(t)
        vel.append(np.broadcast_to(rd, t.shape) / lead)
        acc.append(np.broadcast_to(rdd, t.shape) / lead)
        ref_idx.append(np.full(t.shape, i))
    v = np.concatenate(vel)
    a = np.concatenate(acc)
    tt = np.tile(t, len(references))
    ri = np.concatenate(ref_idx)
    nom = _nominal_static(nominal)
    f_hat = _static_friction(v, {k: np.asarray(x, float) for k, x in nom.items()})
    uncertain = [k for k in _STATIC_FIELDS if k in uncertainty.friction]
    jf_lo, jf_hi = uncertainty.inertia_factor
    inertia_part = max(abs(jf_lo - 1.0), abs(jf_hi - 1.0)) * j_hat * float(np.max(np.abs(a)))
    friction_part = 0.0
    n_vert = 0
    best_val, best_k = -1.0, 0
    best_vertex: dict[str, float] = {}
    for combo in itertools.product(*[(0, 1)] * len(uncertain)):
        par = dict(nom)
        for name, c in zip(uncertain, combo, strict=True):
            par[name] = uncertainty.friction[name][c]
        for side in ("fc", "fs", "vs", "sigma2"):
            neg = f"{side}_neg"
            # a symmetric nominal side without its own range follows the positive side
            if neg not in uncertainty.friction and side in uncertainty.friction and (
                nom[neg] == nom[side]
            ):
                par[neg] = par[side]
        f_err = _static_friction(v, {k: np.asarray(x, float) for k, x in par.items()}) - f_hat
        friction_part = max(friction_part, float(np.max(np.abs(f_err))))
        for jf in sorted({jf_lo, jf_hi}):
            n_vert += 1
            delta = np.abs((jf - 1.0) * j_hat * a + f_err)
            k = int(np.argmax(delta))
            if delta[k] > best_val:
                best_val, best_k = float(delta[k]), k
                best_vertex = {"J_factor": jf, **par}
    k = best_k
    worst = {
        **{kk: float(vv) for kk, vv in best_vertex.items()},
        "reference_index": float(ri[k]),
        "t_s": float(tt[k]),
        "theta_dot_rad_s": float(v[k]),
        "theta_ddot_rad_s2": float(a[k]),
    }
    val = best_val
    return GainBound(
        delta_max=val, eta=eta, k_u=k_u, inertia_part=inertia_part,
        friction_part=friction_part, worst=worst, n_vertices=n_vert,
    )


# ---------------------------------------------------------------------------------------
# λ, η, φ
# ---------------------------------------------------------------------------------------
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
class PhiChoice:
    """φ from the margin rule (module docstring).

    Attributes
    ----------
    phi : float
        Chosen φ [rad/s].
    meets_spec : bool
        False if no candidate met the margins (then the largest candidate is returned).
    loops : dict
        ``"K_high"`` / ``"K_low"``: :class:`~smcdesign.analysis.DiscreteLoop` at the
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


# ---------------------------------------------------------------------------------------
# robust stability certificate
# ---------------------------------------------------------------------------------------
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


@dataclass(frozen=True)
class RobustCertificate:
    """Common quadratic Lyapunov certificate of the linearised discrete loop.

    Attributes
    ----------
    feasible : bool
        True if a common V(x) = xᵀPx, P ≻ 0, with A_iᵀPA_i − P ≺ 0 at every grid point was
        found and verified. Verification: with P = MᵀM, the condition is equivalent to
        ‖M A_i M⁻¹‖₂ < 1; ``contraction`` is the largest of these norms.
    points : list of dict
        Grid points: ``inertia`` [kg·m²], ``sigma0`` [N·m/rad], ``spectral_radius`` and,
        when feasible, ``decay`` = ‖M A_i M⁻¹‖₂ (< 1: decrease of √V per sample).
    failing : dict or None
        The point named as the cause when infeasible (``reason`` says why).
    M : ndarray or None
        The certificate transform (x̃ = M x on the retained states); P = MᵀM.
    states : list of str
        The retained closed-loop states (states that feed no other state are removed:
        the loop is block triangular in them; their own block must be stable, checked).
    iterations : int
        SDP solves used.
    solver, status : str
        cvxpy solver and the last status.
    condition_number : float
        cond(P) in the diagonally scaled coordinates (nan if infeasible).
    contraction : float
        max_i ‖M A_i M⁻¹‖₂ (nan if no candidate).
    """

    feasible: bool
    points: list[dict[str, float]]
    failing: dict[str, Any] | None
    M: FloatArray | None
    states: list[str]
    iterations: int
    solver: str
    status: str
    condition_number: float
    contraction: float
    K: float

    def to_dict(self) -> dict[str, Any]:
        """Plain dict (M omitted)."""
        def fin(x: float) -> float | None:
            return float(x) if math.isfinite(x) else None

        return {
            "feasible": self.feasible,
            "K_V": self.K,
            "solver": self.solver,
            "status": self.status,
            "iterations": self.iterations,
            "n_points": len(self.points),
            "points": self.points,
            "failing_vertex": self.failing,
            "state_dimension": len(self.states),
            "states": list(self.states),
            "condition_number": fin(self.condition_number),
            "contraction": fin(self.contraction),
        }


def _live_states(As: list[FloatArray]) -> list[int]:
    """States that some other retained state depends on (iteratively), for all A_i."""
    n = As[0].shape[0]
    live = set(range(n))
    changed = True
    while changed:
        changed = False
        for j in sorted(live):
            others = [i for i in live if i != j]
            if all(not np.any(A[others, j]) for A in As):
                live.discard(j)
                changed = True
    return sorted(live)


def _sym_sqrt(P: FloatArray) -> tuple[FloatArray, FloatArray]:
    w, V = np.linalg.eigh(0.5 * (P + P.T))
    w = np.maximum(w, 1e-300)
    return (V * np.sqrt(w)) @ V.T, (V / np.sqrt(w)) @ V.T


def _real_modal(A: FloatArray) -> FloatArray | None:
    """Real modal basis [.., Re v, Im v, ..] of A (None if badly conditioned)."""
    ev, V = np.linalg.eig(A)
    cols: list[FloatArray] = []
    used = np.zeros(ev.size, bool)
    for i in np.argsort(-np.abs(ev)):
        if used[i]:
            continue
        used[i] = True
        nv = np.linalg.norm(V[:, i])
        if abs(ev[i].imag) <= 1e-12 * max(1.0, abs(ev[i])):
            cols.append(np.real(V[:, i]) / nv)
            continue
        j = [k for k in range(ev.size) if not used[k]
             and abs(ev[k] - np.conj(ev[i])) <= 1e-9 * abs(ev[i])]
        if not j:
            return None
        used[j[0]] = True
        cols += [np.real(V[:, i]) / nv, np.imag(V[:, i]) / nv]
    T = np.array(cols).T
    if T.shape != A.shape or not np.isfinite(np.linalg.cond(T)) or np.linalg.cond(T) > 1e8:
        return None
    return T


def _sdp_step(As: list[FloatArray], kappa: float, solver: str | None
              ) -> tuple[str, str, float, FloatArray | None]:
    """min s s.t. I ⪯ P ⪯ κI, A_iᵀPA_i − P ⪯ sI (always feasible).

    Only an improving P is needed (the certificate is verified independently), so an
    inaccurate solution is accepted; on a solver failure the step is retried with a smaller
    κ and then with SCS (capped iterations).
    """
    import cvxpy as cp

    n = As[0].shape[0]
    eye = np.eye(n)
    installed = cp.installed_solvers()
    attempts: list[tuple[str, float, dict[str, Any]]]
    if solver is not None:
        attempts = [(solver, kappa, {})]
    else:
        attempts = [(x, k, o) for x, k, o in (
            ("CLARABEL", kappa, {}),
            ("CLARABEL", math.sqrt(kappa), {}),
            ("SCS", math.sqrt(kappa), {"max_iters": 20000, "eps": 1e-7}),
        ) if x in installed]
    if not attempts:
        raise ValueError("no SDP solver available: install clarabel or scs")
    status = "not solved"
    for used, kap, opts in attempts:
        P = cp.Variable((n, n), symmetric=True)
        s = cp.Variable()
        cons = [P >> eye, P << kap * eye]
        for A in As:
            M = A.T @ P @ A - P
            cons.append(0.5 * (M + M.T) << s * eye)
        prob = cp.Problem(cp.Minimize(s), cons)
        try:
            with warnings.catch_warnings():  # "solution may be inaccurate": verified below
                warnings.simplefilter("ignore", UserWarning)
                prob.solve(solver=used, **opts)
        except cp.error.SolverError as exc:
            status = f"solver error ({exc})"
            continue
        status = str(prob.status)
        if P.value is not None and s.value is not None and np.all(np.isfinite(P.value)):
            return used, status, float(s.value), 0.5 * (P.value + P.value.T)
    return attempts[-1][0], status, math.inf, None


def robust_certificate(
    mech: BallScrewParams,
    friction: LuGreParams,
    params: SMCParams,
    *,
    inertia: tuple[float, float],
    sigma0: tuple[float, float],
    K: float,
    delay: int | None = None,
    grid: int = 2,
    solver: str | None = None,
    kappa: float = 1e3,
    max_iter: int = 25,
) -> RobustCertificate:
    """Common-Lyapunov LMI over a grid on the (inertia, σ0) box (module docstring).

    Numerics: the closed loop is built in physical states (the same for every point);
    states that feed no other state are dropped (block-triangular, their own block is
    checked); conserved modes are projected out; a common diagonal scaling
    (``scipy.linalg.matrix_balance`` of mean |A_i|) is applied, then the real modal basis
    and Lyapunov metric of the box centre. Even so the Lyapunov matrix of this loop needs a
    condition number ~1e7–1e10 (high loop gain, slow flexure mode), beyond what one
    interior-point solve resolves, so the LMI is solved as a sequence: each step solves
    min s s.t. I ⪯ P ⪯ κI, A_iᵀPA_i − P ⪯ sI in the current coordinates and re-expresses
    the matrices in the metric of P (x ← P^{1/2}x). It stops with a certificate as soon as
    every ‖A_i‖₂ < 1 in the current coordinates, and declares failure when s stalls ≥ 0.

    Parameters
    ----------
    mech, friction : BallScrewParams, LuGreParams
        The true-plant model whose inertia (lumped in J_rot, :func:`with_inertia`) and σ0
        vary; the other parameters stay.
    params : SMCParams
        Controller design (φ > 0), frozen at gain ``K`` [V].
    inertia : (float, float)
        Range of the effective inertia J [kg·m²].
    sigma0 : (float, float)
        Range of the bristle stiffness σ0 [N·m/rad].
    grid : int
        Points per axis (2 = the four vertices).
    solver : str, optional
        cvxpy solver (default CLARABEL, falling back to SCS).
    kappa, max_iter : float, int
        Condition bound of P per step, and the number of steps.
    """
    import scipy.linalg

    j_lo, j_hi = _range("inertia", inertia, "kg·m²")
    s_lo, s_hi = _range("sigma0", sigma0, "N·m/rad")
    if s_lo <= 0:
        raise ValueError(f"sigma0 must be > 0 [N·m/rad], got {sigma0!r}")
    if isinstance(grid, bool) or not isinstance(grid, int) or grid < 2:
        raise ValueError(f"grid must be an integer >= 2, got {grid!r}")
    js = np.unique(np.linspace(j_lo, j_hi, grid))
    ss = np.unique(np.linspace(s_lo, s_hi, grid))
    pts: list[dict[str, float]] = []
    As: list[FloatArray] = []
    labels: list[str] = []

    def build(J: float, s0: float) -> DiscreteLoop:
        pl = two_mass_model(with_inertia(mech, J), dataclasses.replace(friction, sigma0=s0))
        return discrete_loop(pl, params, K=K, delay=delay, with_margins=False)

    for J in js:
        for s0 in ss:
            dl = build(float(J), float(s0))
            As.append(np.asarray(dl.closed_loop.A, float))
            labels = list(dl.closed_loop.state_labels)
            pts.append({"inertia": float(J), "sigma0": float(s0),
                        "spectral_radius": dl.max_pole_modulus})
    centre = np.asarray(build(0.5 * (j_lo + j_hi), 0.5 * (s_lo + s_hi)).closed_loop.A, float)

    def fail(i: int, reason: str, status: str, solver_used: str = "none",
             iters: int = 0) -> RobustCertificate:
        return RobustCertificate(False, pts, {**pts[i], "reason": reason}, None, kept,
                                 iters, solver_used, status, math.nan, math.nan, float(K))

    live = _live_states(As + [centre])
    kept = [labels[i] for i in live]
    unstable = [i for i, p in enumerate(pts) if p["spectral_radius"] >= 1.0]
    if unstable:
        i = max(unstable, key=lambda k: pts[k]["spectral_radius"])
        return fail(i, f"the loop at inertia={pts[i]['inertia']:.4g} kg·m², sigma0="
                    f"{pts[i]['sigma0']:.4g} N·m/rad is unstable (spectral radius "
                    f"{pts[i]['spectral_radius']:.6f} >= 1)", "vertex unstable")
    dead = [i for i in range(centre.shape[0]) if i not in live]
    for i, A in enumerate(As):
        if dead and np.max(np.abs(np.linalg.eigvals(A[np.ix_(dead, dead)]))) >= 1.0:
            return fail(i, "the block of the dropped states is not stable", "dead block unstable")
    Al = [A[np.ix_(live, live)] for A in As + [centre]]
    Abar = np.mean([np.abs(A) for A in Al], axis=0)
    _, (d, _) = scipy.linalg.matrix_balance(Abar, permute=False, separate=True)
    d = np.asarray(d, float)
    Ats = _project_conserved([np.asarray(A * d[None, :] / d[:, None], float) for A in Al])
    Ac = Ats.pop()
    base = Ats
    Tm = _real_modal(Ac)
    M = np.diag(1.0 / d)  # x̃ = M x (on the retained states, before any projection)
    if Tm is not None:
        Ti = np.linalg.inv(Tm)
        Ac = Ti @ Ac @ Tm
    else:
        Ti = np.eye(Ac.shape[0])
    Pc = scipy.linalg.solve_discrete_lyapunov(Ac.T, np.eye(Ac.shape[0]))
    R, _ = _sym_sqrt(Pc)
    W = R @ Ti  # current coordinates: ξ = W x̃ (x̃: scaled, projected states)

    def in_metric(Wm: FloatArray) -> list[FloatArray]:
        # W B W⁻¹ recomputed from the scaled matrices (independent of the iteration path)
        return [np.asarray(np.linalg.solve(Wm.T, (Wm @ B).T).T, np.float64) for B in base]

    s_prev = math.inf
    used, status = "none", "not solved"
    it = 0
    best = math.inf
    while True:
        Ats = in_metric(W)
        norms = [float(np.linalg.norm(A, 2)) for A in Ats]
        if max(norms) < 1.0 - 1e-6:
            for p, nv in zip(pts, norms, strict=True):
                p["decay"] = nv
            Mfull = W @ M if W.shape[1] == len(live) else None
            return RobustCertificate(
                True, pts, None, Mfull, kept, it, used, status,
                float(np.linalg.cond(W)) ** 2, max(norms), float(K))
        best = min(best, max(norms))
        if it >= max_iter:
            break
        it += 1
        used, status, sv, P = _sdp_step(Ats, kappa, solver)
        if P is None:
            break
        R, _ = _sym_sqrt(P)
        W = R @ W
        if sv >= 0 and (s_prev - sv) <= 0.02 * abs(sv):
            break  # stalled: no common P (within the steps) — less than 2 % progress
        s_prev = sv
    Ats = in_metric(W)
    inc = [float(np.max(np.linalg.eigvalsh(0.5 * (A.T @ A + (A.T @ A).T))) - 1.0)
           for A in Ats]
    i = int(np.argmax(inc))
    if math.isfinite(s_prev):
        reason = (f"no common quadratic Lyapunov function found (stalled with max "
                  f"eig(A_iᵀPA_i − P) = {inc[i]:.3g} λmin(P)); largest at inertia="
                  f"{pts[i]['inertia']:.4g} kg·m², sigma0={pts[i]['sigma0']:.4g} N·m/rad")
    else:
        reason = f"SDP solver failed ({status})"
    return fail(i, reason, status, used, it)


def _project_conserved(As: list[FloatArray]) -> list[FloatArray]:
    """Restrict to the complement of conserved modes common to all A_i (eigenvalue 1).

    A left eigenvector w with wᵀA_i = wᵀ for every i is a conserved quantity (e.g.
    ẑ − θ_prev with first differences); null(wᵀ) is invariant under all A_i and carries the
    other modes, so the LMI is posed on it.
    """
    import scipy.linalg

    ev, vl = scipy.linalg.eig(As[0], left=True, right=False)
    W = []
    for i, lam in enumerate(ev):
        if abs(lam - 1.0) < 1e-7:
            w = np.real_if_close(vl[:, i])
            if np.iscomplexobj(w):
                continue
            w = w / np.linalg.norm(w)
            if all(np.linalg.norm(w @ A - w) < 1e-8 * np.linalg.norm(A) for A in As):
                W.append(w)
    if not W:
        return As
    _, sv, Vt = np.linalg.svd(np.array(W))
    r = int(np.sum(sv > 1e-10))
    V = Vt[r:].T  # orthonormal basis of null(Wᵀ)
    return [V.T @ A @ V for A in As]


# ---------------------------------------------------------------------------------------
# study configuration
# ---------------------------------------------------------------------------------------
@dataclass(frozen=True)
class DesignRules:
    """Design rules (see module docstring). Units: η_min [V], reach_time [s], φ [rad/s]."""

    k_flex: float = 5.0
    lambda_T_max: float = 0.05
    lam: float | None = None
    eta_min: float = 0.01
    reach_time: float = 0.005
    phi_candidates: tuple[float, ...] = tuple(float(x) for x in np.geomspace(0.02, 2.0, 11))
    gm_min_db: float = 3.0
    pm_min_deg: float = 30.0


@dataclass(frozen=True)
class ControllerConfig:
    """Controller structure: gain law, pairing, estimator, saturation."""

    gain: Literal["fixed", "variable"] = "variable"
    pairing: Literal["causal", "literal"] = "causal"
    kalman: bool = True
    kalman_process_noise: float = 1e-3
    kalman_measurement_noise: float = 1e-9
    kalman_disturbance_noise: float | None = None
    u_max: float = 10.0
    K_max: float | None = None


@dataclass(frozen=True)
class AnalysisConfig:
    """Operating condition and grids of ``smcdesign analyze``."""

    payload_kg: float = 0.0
    reference: Reference = field(default_factory=lambda: Sine(1e-6, 2.0))
    t_final: float = 0.5
    lambda_grid: tuple[float, ...] = (50.0, 100.0, 158.0, 250.0, 400.0)
    phi_grid: tuple[float, ...] = (0.02, 0.05, 0.1, 0.2, 0.5, 1.0)
    certificate_grid: int = 2


@dataclass(frozen=True)
class GridConfig:
    """Operating conditions of the gain table and the simulation length."""

    payload_kg: tuple[float, ...] = (0.0, 5.0)
    amplitude_m: tuple[float, ...] = (1e-6, 5e-6)
    frequency_hz: tuple[float, ...] = (1.0, 2.0)
    mode: str = "sine"
    t_final: float = 0.4
    t_start: float = 0.1


@dataclass(frozen=True)
class StudyConfig:
    """A complete study: plant, friction, instruments, design rules, uncertainty, grids."""

    name: str
    source: str
    mech: BallScrewParams
    friction_true: LuGreParams
    friction_nominal: LuGreParams
    instruments: Instruments
    T: float
    controller: ControllerConfig
    design: DesignRules
    uncertainty: UncertaintySet
    analysis: AnalysisConfig
    grid: GridConfig

    def parameter_hash(self) -> str:
        """sha256 of the plant and friction parameters (see :func:`parameter_hash`)."""
        return parameter_hash(self.mech, self.friction_true, self.friction_nominal)

    def to_dict(self) -> dict[str, Any]:
        """Plain dict of the parsed configuration."""
        return {
            "name": self.name,
            "source": self.source,
            "sample_time_s": self.T,
            "plant": self.mech.to_dict(),
            "friction_true": self.friction_true.to_dict(),
            "friction_nominal": self.friction_nominal.to_dict(),
            "instruments": dataclasses.asdict(self.instruments),
            "controller": dataclasses.asdict(self.controller),
            "design": {k: (list(v) if isinstance(v, tuple) else v)
                       for k, v in dataclasses.asdict(self.design).items()},
            "uncertainty": self.uncertainty.to_dict(),
            "analysis": {
                "payload_kg": self.analysis.payload_kg,
                "reference": self.analysis.reference.to_dict(),
                "t_final": self.analysis.t_final,
                "lambda_grid": list(self.analysis.lambda_grid),
                "phi_grid": list(self.analysis.phi_grid),
                "certificate_grid": self.analysis.certificate_grid,
            },
            "grid": {k: (list(v) if isinstance(v, tuple) else v)
                     for k, v in dataclasses.asdict(self.grid).items()},
        }


def parameter_hash(mech: BallScrewParams, true: LuGreParams, nominal: LuGreParams) -> str:
    """sha256 (hex) of the canonical JSON of the plant, true and nominal friction parameters."""
    blob = json.dumps(
        {"plant": mech.to_dict(), "friction_true": true.to_dict(),
         "friction_nominal": nominal.to_dict()},
        sort_keys=True, separators=(",", ":"),
    )
    return hashlib.sha256(blob.encode("utf-8")).hexdigest()


class _Table:
    """Reads one TOML table and names the file/table/key in every error."""

    def __init__(self, src: str, name: str, data: Any):
        if not isinstance(data, Mapping):
            raise ConfigError(f"{src}: [{name}] must be a table, got {type(data).__name__}")
        self.src, self.name, self.data = src, name, dict(data)
        self.used: set[str] = set()

    def where(self, key: str) -> str:
        return f"{self.src}: [{self.name}] {key}"

    def get(self, key: str, default: Any = None) -> Any:
        self.used.add(key)
        return self.data.get(key, default)

    def number(self, key: str, default: float | None, unit: str, *, positive: bool = False,
               nonneg: bool = False) -> float:
        val = self.get(key, default)
        if val is None:
            raise ConfigError(f"{self.where(key)}: missing (a number [{unit}])")
        try:
            return _finite(key, val, unit, positive=positive, nonneg=nonneg)
        except ValueError as exc:
            raise ConfigError(f"{self.where(key)}: {exc}") from None

    def numbers(self, key: str, default: Sequence[float], unit: str, *,
                positive: bool = False, nonneg: bool = False) -> tuple[float, ...]:
        val = self.get(key, list(default))
        if not isinstance(val, list) or not val:
            raise ConfigError(f"{self.where(key)}: must be a non-empty list of numbers "
                              f"[{unit}], got {val!r}")
        try:
            return tuple(_finite(f"{key}[{i}]", v, unit, positive=positive, nonneg=nonneg)
                         for i, v in enumerate(val))
        except ValueError as exc:
            raise ConfigError(f"{self.where(key)}: {exc}") from None

    def choice(self, key: str, default: str, options: Sequence[str]) -> str:
        val = self.get(key, default)
        if val not in options:
            raise ConfigError(f"{self.where(key)}: must be one of {list(options)}, got {val!r}")
        return str(val)

    def boolean(self, key: str, default: bool) -> bool:
        val = self.get(key, default)
        if not isinstance(val, bool):
            raise ConfigError(f"{self.where(key)}: must be true or false, got {val!r}")
        return val

    def finish(self) -> None:
        extra = sorted(set(self.data) - self.used)
        if extra:
            raise ConfigError(f"{self.src}: [{self.name}] unknown key(s): {', '.join(extra)}")


def _obj(src: str, name: str, data: Any, factory: Any) -> Any:
    if not isinstance(data, Mapping):
        raise ConfigError(f"{src}: [{name}] must be a table, got {type(data).__name__}")
    try:
        return factory(data)
    except ConfigError:
        raise
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{src}: [{name}] {exc}") from None


def load_study(path: str | Path | None = None) -> StudyConfig:
    """Parse a study TOML file (default: the bundled ``smcdesign/data/study.toml``).

    Raises
    ------
    ConfigError
        For unreadable TOML, unknown tables or keys, and invalid values; the message names
        the file, the table and the key.
    FileNotFoundError
        If ``path`` does not exist.
    """
    try:
        import tomllib
    except ModuleNotFoundError:  # pragma: no cover - Python 3.10
        import tomli as tomllib  # type: ignore[no-redef]
    p = DEFAULT_STUDY if path is None else Path(path)
    src = str(p)
    text = p.read_text(encoding="utf-8")
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{src}: invalid TOML: {exc}") from None
    known = {"study", "plant", "friction", "instruments", "controller", "design",
             "uncertainty", "analysis", "grid"}
    extra = sorted(set(raw) - known)
    if extra:
        raise ConfigError(f"{src}: unknown table(s): {', '.join(extra)}")

    st = _Table(src, "study", raw.get("study", {}))
    name = str(st.get("name", p.stem))
    T = st.number("sample_time", 2e-4, "s", positive=True)
    st.finish()

    mech = _obj(src, "plant", raw.get("plant", {}), BallScrewParams.from_dict)
    fr = raw.get("friction")
    if not isinstance(fr, Mapping):
        raise ConfigError(f"{src}: [friction] missing: needs [friction.true] and "
                          "[friction.nominal]")
    extra = sorted(set(fr) - {"true", "nominal"})
    if extra:
        raise ConfigError(f"{src}: [friction] unknown key(s): {', '.join(extra)}")
    for sub in ("true", "nominal"):
        if sub not in fr:
            raise ConfigError(f"{src}: [friction.{sub}] missing")
    f_true = _obj(src, "friction.true", fr["true"], LuGreParams.from_dict)
    f_nom = _obj(src, "friction.nominal", fr["nominal"], LuGreParams.from_dict)

    it = _Table(src, "instruments", raw.get("instruments", {}))
    delay = it.get("delay", 1)
    seed = it.get("seed", 0)
    if delay not in (0, 1) or isinstance(delay, bool):
        raise ConfigError(f"{it.where('delay')}: must be 0 or 1 samples, got {delay!r}")
    if not isinstance(seed, int) or isinstance(seed, bool):
        raise ConfigError(f"{it.where('seed')}: must be an integer, got {seed!r}")
    instruments = Instruments(
        quantization=it.number("quantization", 0.0, "m", nonneg=True),
        noise_std=it.number("noise_std", 0.0, "m", nonneg=True),
        delay=int(delay),
        u_max=it.number("u_max", mech.u_max, "V", positive=True),
        seed=seed,
    )
    it.finish()

    ct = _Table(src, "controller", raw.get("controller", {}))
    kmax = ct.get("K_max", None)
    controller = ControllerConfig(
        gain=cast(Literal["fixed", "variable"],
                  ct.choice("gain", "variable", ("variable", "fixed"))),
        pairing=cast(Literal["causal", "literal"],
                     ct.choice("pairing", "causal", ("causal", "literal"))),
        kalman=ct.boolean("kalman", True),
        kalman_process_noise=ct.number("kalman_process_noise", 1e-3, "N·m", positive=True),
        kalman_measurement_noise=ct.number("kalman_measurement_noise", 1e-9, "m",
                                           positive=True),
        kalman_disturbance_noise=(
            None if ct.get("kalman_disturbance_noise", 0.0) in (None, 0, 0.0)
            else ct.number("kalman_disturbance_noise", 0.0, "N·m", positive=True)),
        u_max=ct.number("u_max", instruments.u_max, "V", positive=True),
        K_max=None if kmax is None else ct.number("K_max", None, "V", positive=True),
    )
    ct.finish()

    dt = _Table(src, "design", raw.get("design", {}))
    lam_raw = dt.get("lambda", "auto")
    if lam_raw == "auto":
        lam_over = None
    else:
        lam_over = dt.number("lambda", None, "1/s", positive=True)
    d0 = DesignRules()
    rules = DesignRules(
        k_flex=dt.number("k_flex", d0.k_flex, "-", positive=True),
        lambda_T_max=dt.number("lambda_T_max", d0.lambda_T_max, "-", positive=True),
        lam=lam_over,
        eta_min=dt.number("eta_min", d0.eta_min, "V", nonneg=True),
        reach_time=dt.number("reach_time", d0.reach_time, "s", positive=True),
        phi_candidates=dt.numbers("phi_candidates", d0.phi_candidates, "rad/s", positive=True),
        gm_min_db=dt.number("gm_min_db", d0.gm_min_db, "dB"),
        pm_min_deg=dt.number("pm_min_deg", d0.pm_min_deg, "deg"),
    )
    dt.finish()

    ut = _Table(src, "uncertainty", raw.get("uncertainty", {}))
    ranges: dict[str, tuple[float, float]] = {}
    for k in ut.data:
        if k == "inertia_factor":
            continue
        if k not in _FRICTION_FIELDS:
            continue  # reported by finish()
        try:
            ranges[k] = _range(k, ut.get(k), "torque units")
        except ValueError as exc:
            raise ConfigError(f"{ut.where(k)}: {exc}") from None
    try:
        unc = UncertaintySet(
            inertia_factor=_range("inertia_factor", ut.get("inertia_factor", [1.0, 1.0]),
                                  "-"),
            friction=ranges,
        )
    except ValueError as exc:
        raise ConfigError(f"{ut.where('inertia_factor')}: {exc}") from None
    ut.finish()

    at = _Table(src, "analysis", raw.get("analysis", {}))
    a0 = AnalysisConfig()
    ref_raw = at.get("reference", None)
    if ref_raw is None:
        ref = a0.reference
    else:
        from smcdesign.references import reference_from_dict

        try:
            ref = reference_from_dict(ref_raw)
        except (TypeError, ValueError) as exc:
            raise ConfigError(f"{at.where('reference')}: {exc}") from None
    cg = at.get("certificate_grid", a0.certificate_grid)
    if not isinstance(cg, int) or isinstance(cg, bool) or cg < 2:
        raise ConfigError(f"{at.where('certificate_grid')}: must be an integer >= 2, "
                          f"got {cg!r}")
    analysis = AnalysisConfig(
        payload_kg=at.number("payload_kg", a0.payload_kg, "kg", nonneg=True),
        reference=ref,
        t_final=at.number("t_final", a0.t_final, "s", positive=True),
        lambda_grid=at.numbers("lambda_grid", a0.lambda_grid, "1/s", positive=True),
        phi_grid=at.numbers("phi_grid", a0.phi_grid, "rad/s", positive=True),
        certificate_grid=cg,
    )
    at.finish()

    gt = _Table(src, "grid", raw.get("grid", {}))
    g0 = GridConfig()
    grid = GridConfig(
        payload_kg=gt.numbers("payload_kg", g0.payload_kg, "kg", nonneg=True),
        amplitude_m=gt.numbers("amplitude_m", g0.amplitude_m, "m", positive=True),
        frequency_hz=gt.numbers("frequency_hz", g0.frequency_hz, "Hz", positive=True),
        mode=gt.choice("mode", g0.mode, ("sine", "one_minus_cos")),
        t_final=gt.number("t_final", g0.t_final, "s", positive=True),
        t_start=gt.number("t_start", g0.t_start, "s", nonneg=True),
    )
    gt.finish()
    if grid.t_start >= grid.t_final:
        raise ConfigError(f"{gt.where('t_start')}: must be < t_final = {grid.t_final!r} s, "
                          f"got {grid.t_start!r}")
    for key in ("payload_kg", "amplitude_m", "frequency_hz"):
        vals = getattr(grid, key)
        if any(b <= a for a, b in zip(vals, vals[1:], strict=False)):
            raise ConfigError(f"{gt.where(key)}: must be strictly increasing, got {list(vals)}")
    return StudyConfig(
        name=name, source=src, mech=mech, friction_true=f_true, friction_nominal=f_nom,
        instruments=instruments, T=T, controller=controller, design=rules, uncertainty=unc,
        analysis=analysis, grid=grid,
    )


# ---------------------------------------------------------------------------------------
# design at one operating condition, and the gain table
# ---------------------------------------------------------------------------------------
@dataclass(frozen=True)
class DesignPoint:
    """The rules applied at one operating condition (payload, references).

    ``params`` is the recommended controller (the study's gain law, λ, φ, η);
    ``gain_bound.K`` [V] the fixed-K equivalent, at which the linear analyses freeze K.
    """

    payload_kg: float
    mech: BallScrewParams
    plant_true: PlantModel
    plant_nominal: PlantModel
    kalman: KalmanEstimator | None
    lam: LambdaChoice
    eta: EtaChoice
    gain_bound: GainBound
    phi: PhiChoice
    params: SMCParams
    references: tuple[Reference, ...]

    @property
    def K_fixed(self) -> float:
        """Fixed-K equivalent [V]."""
        return self.gain_bound.K

    def to_dict(self) -> dict[str, Any]:
        """Plain dict of the choices."""
        return {
            "payload_kg": self.payload_kg,
            "j_hat_kg_m2": self.params.j_hat,
            "lambda": self.lam.to_dict(),
            "eta": self.eta.to_dict(),
            "switching_gain": self.gain_bound.to_dict(),
            "phi": self.phi.to_dict(),
            "controller": self.controller().describe(),
        }

    def controller(self) -> SlidingModeController:
        """The recommended controller."""
        return SlidingModeController(self.params)


def design_point(
    study: StudyConfig,
    *,
    payload_kg: float = 0.0,
    references: Sequence[Reference] | None = None,
    t_final: float | None = None,
) -> DesignPoint:
    """Apply the design rules of ``study`` with an added slide payload [kg].

    The design uses the nominal model (nominal friction; payload known); the true plant
    (true friction) is returned for simulation. The gain bound is evaluated over
    ``references`` (default: the study's analysis reference) for ``t_final`` seconds.
    """
    payload_kg = _finite("payload_kg", payload_kg, "kg", nonneg=True)
    mech = dataclasses.replace(study.mech, m2=study.mech.m2 + payload_kg)
    refs = tuple(references) if references is not None else (study.analysis.reference,)
    tf = study.analysis.t_final if t_final is None else t_final
    p_true = two_mass_model(mech, study.friction_true)
    p_nom = two_mass_model(mech, study.friction_nominal)
    ctl, rules = study.controller, study.design
    kf = design_kalman(p_nom, study.T, process_noise_torque=ctl.kalman_process_noise,
                       measurement_noise=ctl.kalman_measurement_noise,
                       disturbance_noise=ctl.kalman_disturbance_noise) if ctl.kalman else None
    j_hat = mech.inertia
    lam = choose_lambda(p_nom, study.T, k_flex=rules.k_flex, lambda_T_max=rules.lambda_T_max,
                        override=rules.lam)
    eta = choose_eta(refs, j_hat=j_hat, lam=lam.lam, lead=mech.lead, k_u=mech.k_u,
                     reach_time=rules.reach_time, eta_min=rules.eta_min)
    bound = switching_gain_bound(j_hat, study.friction_nominal, study.uncertainty, refs,
                                 lead=mech.lead, k_u=mech.k_u, eta=eta.eta, t_final=tf,
                                 T=study.T)
    base = SMCParams(
        lam=lam.lam, j_hat=j_hat, k_u=mech.k_u, lead=mech.lead,
        gain=ctl.gain, K=bound.K, eta=eta.eta, pairing=ctl.pairing, phi=rules.phi_candidates[0],
        K_max=ctl.K_max, friction=study.friction_nominal, delay=study.instruments.delay,
        u_max=ctl.u_max, T=study.T, kalman=kf,
    )
    phi = choose_phi(p_nom, base, K_high=bound.K, K_low=eta.eta,
                     candidates=rules.phi_candidates, gm_min_db=rules.gm_min_db,
                     pm_min_deg=rules.pm_min_deg)
    params = dataclasses.replace(base, phi=phi.phi)
    return DesignPoint(
        payload_kg=payload_kg, mech=mech, plant_true=p_true, plant_nominal=p_nom, kalman=kf,
        lam=lam, eta=eta, gain_bound=bound, phi=phi, params=params, references=refs,
    )


#: Columns of the gain table: name -> unit.
GAIN_COLUMNS: dict[str, str] = {
    "payload_kg": "kg",
    "amplitude_m": "m",
    "frequency_hz": "Hz",
    "lambda_per_s": "1/s",
    "phi_rad_per_s": "rad/s",
    "eta_V": "V",
    "K_fixed_V": "V",
    "K_mean_V": "V",
    "K_peak_V": "V",
    "rms_error_nm": "nm",
    "max_error_nm": "nm",
    "gain_margin_db": "dB",
    "phase_margin_deg": "deg",
    "flexure_hz": "Hz",
}


@dataclass(frozen=True)
class GainRow:
    """One operating condition of the gain table (units in :data:`GAIN_COLUMNS`)."""

    payload_kg: float
    amplitude_m: float
    frequency_hz: float
    lambda_per_s: float
    phi_rad_per_s: float
    eta_V: float
    K_fixed_V: float
    K_mean_V: float
    K_peak_V: float
    rms_error_nm: float
    max_error_nm: float
    gain_margin_db: float
    phase_margin_deg: float
    flexure_hz: float

    def to_dict(self) -> dict[str, float]:
        """Plain dict."""
        return {k: float(getattr(self, k)) for k in GAIN_COLUMNS}


@dataclass(frozen=True)
class GainTable:
    """Gain table over (payload, amplitude, frequency), rows in C order of the axes."""

    rows: tuple[GainRow, ...]
    payload_kg: tuple[float, ...]
    amplitude_m: tuple[float, ...]
    frequency_hz: tuple[float, ...]
    metadata: dict[str, Any]

    def column(self, name: str) -> FloatArray:
        """One column as an array (row order)."""
        if name not in GAIN_COLUMNS:
            raise KeyError(f"no column {name!r}; columns are {list(GAIN_COLUMNS)}")
        return np.array([getattr(r, name) for r in self.rows], float)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict: metadata, units, axes and rows."""
        return {
            "metadata": self.metadata,
            "units": dict(GAIN_COLUMNS),
            "axes": {"payload_kg": list(self.payload_kg),
                     "amplitude_m": list(self.amplitude_m),
                     "frequency_hz": list(self.frequency_hz)},
            "rows": [r.to_dict() for r in self.rows],
        }


def simulate_design(point: DesignPoint, reference: Reference, study: StudyConfig, *,
                    t_final: float, t_start: float) -> dict[str, float]:
    """Short ClosedLoop run of the recommended controller on the true plant.

    Returns K mean/peak [V] and rms/max tracking error [nm] over t ≥ ``t_start``.
    """
    from smcdesign.metrics import gain_statistics, max_abs_error, rms_error

    cl = ClosedLoop(point.plant_true, point.controller(), study.instruments)
    res = cl.run(t_final, reference)
    t = res.t[:-1]
    r, y = res.signals["r"], res.signals["y"]
    Ks = res.signals["K"]
    gs = gain_statistics(Ks[t >= t_start])
    return {
        "K_mean_V": gs.mean,
        "K_peak_V": gs.max,
        "rms_error_nm": 1e9 * rms_error(t, r, y, t_start),
        "max_error_nm": 1e9 * max_abs_error(t, r, y, t_start),
    }


def gain_table(study: StudyConfig, *, progress: Any = None) -> GainTable:
    """Recommended gains and simulated statistics over the study grid.

    For each (payload, amplitude, frequency): :func:`design_point` with the sine reference
    of that row, then :func:`simulate_design` for ``grid.t_final`` seconds (statistics from
    ``grid.t_start``). ``progress`` is an optional callable ``(i, n)``.
    """
    g = study.grid
    combos = list(itertools.product(g.payload_kg, g.amplitude_m, g.frequency_hz))
    rows = []
    for i, (pl, amp, fq) in enumerate(combos):
        ref = Sine(amp, fq, mode=g.mode)  # type: ignore[arg-type]
        pt = design_point(study, payload_kg=pl, references=[ref], t_final=g.t_final)
        stats = simulate_design(pt, ref, study, t_final=g.t_final, t_start=g.t_start)
        dl = pt.phi.loops["K_high"]
        m = dl.margins
        rows.append(GainRow(
            payload_kg=pl, amplitude_m=amp, frequency_hz=fq, lambda_per_s=pt.lam.lam,
            phi_rad_per_s=pt.phi.phi, eta_V=pt.eta.eta, K_fixed_V=pt.K_fixed,
            gain_margin_db=math.nan if m is None else m.gain_margin_db,
            phase_margin_deg=math.nan if m is None else m.phase_margin_deg,
            flexure_hz=pt.lam.omega_flex / (2 * math.pi), **stats,
        ))
        if progress is not None:
            progress(i + 1, len(combos))
    meta = {
        "package": "smcdesign",
        "version": __version__,
        "study": study.name,
        "source": study.source,
        "parameter_sha256": study.parameter_hash(),
        "sample_time_s": study.T,
        "gain_law": study.controller.gain,
        "pairing": study.controller.pairing,
        "kalman": study.controller.kalman,
        "t_final_s": g.t_final,
        "t_start_s": g.t_start,
        "reference_mode": g.mode,
        "plant": study.mech.to_dict(),
        "friction_true": study.friction_true.to_dict(),
        "friction_nominal": study.friction_nominal.to_dict(),
        "uncertainty": study.uncertainty.to_dict(),
        "instruments": dataclasses.asdict(study.instruments),
    }
    return GainTable(rows=tuple(rows), payload_kg=g.payload_kg, amplitude_m=g.amplitude_m,
                     frequency_hz=g.frequency_hz, metadata=meta)
