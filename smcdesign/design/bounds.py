"""Switching-gain bound of the variable-gain SMC over a box of plant uncertainty.

* **Switching gain** (:func:`switching_gain_bound`): the sliding condition S Ṡ ≤ −η|S| needs
  K ≥ sup |J̃ θ̈ + F̃| + η (paper eqs. 13–16) with J̃ = J − Ĵ and F̃ = F − F̂. The supremum is
  taken over an uncertainty box (:class:`UncertaintySet`: inertia factor, LuGre parameter
  ranges) and a set of references, with θ̈ ≈ θ̈d, θ̇ ≈ θ̇d and the friction error evaluated on
  the steady-state (sliding) LuGre map F_ss(v) = sign(v) g(v) + σ2 v. For fixed v, F_ss is
  monotone in every parameter (fc, fs, vs, σ2 and their negative-side twins) and Δ is affine
  in J, so the supremum over the box is attained at its vertices: all 2^m vertices are
  enumerated. The result is also the *fixed-K equivalent* of the variable gain (the fixed
  gain that guarantees the same sliding condition). Transients at velocity reversals
  (presliding) are not in the static map; η and the simulations cover them.
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from smcdesign._core.validate import real
from smcdesign.friction import UNCERTAIN_FIELDS, StribeckSide, as_friction_model, steady_state_map
from smcdesign.sim.references import Reference

__all__ = [
    "UncertaintySet",
    "GainBound",
    "switching_gain_bound",
]

FloatArray = NDArray[np.float64]

#: LuGre fields that enter the steady-state friction map (the gain bound).
_STATIC_FIELDS = ("fc", "fs", "vs", "sigma2", "fc_neg", "fs_neg", "vs_neg", "sigma2_neg")
_FRICTION_FIELDS = UNCERTAIN_FIELDS  # σ0, σ1 and the static fields above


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

    def range_of(self, name: str, nominal: Any) -> tuple[float, float]:
        """Range of a friction field (the nominal value if not uncertain): ``sigma0`` is the
        model's small-motion stiffness, the static fields its steady-state map's sides."""
        if name in self.friction:
            return self.friction[name]
        fm = as_friction_model(nominal)
        if name == "sigma0":
            return fm.stiffness(), fm.stiffness()
        nom, _ = _nominal_static(fm)
        if name not in nom:
            raise ValueError(f"no uncertainty field {name!r} in {sorted(nom)} or sigma0")
        return float(nom[name]), float(nom[name])

    def to_dict(self) -> dict[str, Any]:
        """Plain dict."""
        return {
            "inertia_factor": list(self.inertia_factor),
            "friction": {k: list(v) for k, v in self.friction.items()},
        }


def _static_friction(v: FloatArray, p: Mapping[str, Any], delta: float) -> FloatArray:
    """F_ss(v) = sign(v) g(v) + σ2 v with the sides' terms in ``p`` and Stribeck exponent
    ``delta`` (the one map, :func:`smcdesign.friction.steady_state_map`)."""
    pos = StribeckSide(float(p["fc"]), float(p["fs"]), float(p["vs"]), float(p["sigma2"]))
    neg = StribeckSide(float(p["fc_neg"]), float(p["fs_neg"]), float(p["vs_neg"]),
                       float(p["sigma2_neg"]))
    return steady_state_map(v, pos, neg, delta)


def _nominal_static(nominal: Any) -> tuple[dict[str, float], float]:
    """The static terms of a friction model (or parameter set) by config name, and its δ."""
    fm = as_friction_model(nominal)
    pos, neg = fm.sides()
    return {
        "fc": pos.fc, "fs": pos.fs, "vs": pos.vs, "sigma2": pos.sigma2,
        "fc_neg": neg.fc, "fs_neg": neg.fs, "vs_neg": neg.vs, "sigma2_neg": neg.sigma2,
    }, fm.stribeck_exponent()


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
    nominal: Any,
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
    nominal : FrictionModel or parameters of a registered model
        Friction model of the observer F̂ (torque units); its steady-state map (with its own
        Stribeck exponent δ) is the one the bound varies.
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
    nom, exponent = _nominal_static(nominal)
    f_hat = _static_friction(v, nom, exponent)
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
        f_err = _static_friction(v, par, exponent) - f_hat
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
