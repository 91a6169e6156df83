"""Parameters of the steady-state (Stribeck) friction map: :class:`StaticFrictionParams`.

Imported from :mod:`smcdesign.identification.static` (its public home).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from smcdesign._core.validate import nonnegative, positive
from smcdesign.errors import DataError
from smcdesign.friction import StribeckSide, steady_state_map
from smcdesign.friction.lugre import LuGreParams

__all__ = ["StaticFrictionParams", "STATIC_VECTOR_ORDER"]

FloatArray = NDArray[np.float64]

_SIDE_KEYS = ("fc", "fs", "vs", "sigma2")


@dataclass(frozen=True)
class StaticFrictionParams:
    """Steady-state friction map parameters (the static part of LuGre).

    Parameters
    ----------
    fc, fs : float
        Coulomb and static levels for v > 0 [N or N·m], ``fc >= 0``, ``fs > 0``. Either
        order: ``fs > fc`` is the classical Stribeck peak (friction falling away from rest),
        ``fs < fc`` friction rising from rest (:meth:`shape` says which).
    vs : float
        Stribeck velocity for v > 0 [m/s or rad/s], > 0.
    sigma2 : float
        Viscous coefficient for v > 0 [N·s/m or N·m·s/rad], >= 0.
    delta : float
        Stribeck exponent [-], > 0 (default 2).
    fc_neg, fs_neg, vs_neg, sigma2_neg : float or None
        Magnitudes of the terms for v < 0; ``None`` means symmetric.
    """

    fc: float
    fs: float
    vs: float
    sigma2: float
    delta: float = 2.0
    fc_neg: float | None = None
    fs_neg: float | None = None
    vs_neg: float | None = None
    sigma2_neg: float | None = None

    def __post_init__(self) -> None:
        nonnegative("fc", self.fc)
        positive("fs", self.fs)
        positive("vs", self.vs)
        nonnegative("sigma2", self.sigma2)
        positive("delta", self.delta)
        neg = (self.fc_neg, self.fs_neg, self.vs_neg, self.sigma2_neg)
        if any(v is None for v in neg) and any(v is not None for v in neg):
            raise ValueError("give all of fc_neg, fs_neg, vs_neg, sigma2_neg or none of them")
        if self.fc_neg is not None:
            nonnegative("fc_neg", self.fc_neg)
            positive("fs_neg", float(self.fs_neg))  # type: ignore[arg-type]
            positive("vs_neg", float(self.vs_neg))  # type: ignore[arg-type]
            nonnegative("sigma2_neg", float(self.sigma2_neg))  # type: ignore[arg-type]

    @property
    def asymmetric(self) -> bool:
        """Whether separate negative-side values are given."""
        return self.fc_neg is not None

    def side(self, negative: bool) -> tuple[float, float, float, float]:
        """``(fc, fs, vs, sigma2)`` magnitudes of one side."""
        if negative and self.asymmetric:
            return (
                float(self.fc_neg),  # type: ignore[arg-type]
                float(self.fs_neg),  # type: ignore[arg-type]
                float(self.vs_neg),  # type: ignore[arg-type]
                float(self.sigma2_neg),  # type: ignore[arg-type]
            )
        return (self.fc, self.fs, self.vs, self.sigma2)

    def shape(self, negative: bool = False, rtol: float = 1e-4) -> str:
        """Sign of one side's Stribeck term: ``"falling"`` (fs > fc, a stiction peak),
        ``"rising"`` (fs < fc) or ``"none"`` (|fs − fc| <= ``rtol``·max(fs, fc))."""
        fc, fs, _vs, _s2 = self.side(negative)
        if abs(fs - fc) <= rtol * max(fs, fc):
            return "none"
        return "falling" if fs > fc else "rising"

    def steady_state(self, v: ArrayLike) -> FloatArray:
        """F_ss(v) = sign(v) g(v) + σ2 v for velocity ``v`` [m/s or rad/s]."""
        pos, neg = (StribeckSide(*self.side(negative)) for negative in (False, True))
        return steady_state_map(v, pos, neg, self.delta)

    def to_lugre(self, sigma0: float, sigma1: float) -> LuGreParams:
        """Complete LuGre parameters with bristle stiffness ``sigma0`` and damping ``sigma1``.

        LuGre (:class:`~smcdesign.friction.lugre.LuGreParams`) takes the classical falling
        map only (fs >= fc): a rising map raises :class:`~smcdesign.errors.DataError`.
        """
        for negative, label in ((False, ""), (True, "_neg")):
            fc, fs, _vs, _s2 = self.side(negative)
            if fs < fc:
                raise DataError(
                    f"the static map's Stribeck term rises from rest (fs{label}={fs:.4g} < "
                    f"fc{label}={fc:.4g}); the LuGre model here needs fs >= fc"
                )
        return LuGreParams(
            sigma0=float(sigma0),
            sigma1=float(sigma1),
            sigma2=self.sigma2,
            fc=self.fc,
            fs=self.fs,
            vs=self.vs,
            delta=self.delta,
            fc_neg=self.fc_neg,
            fs_neg=self.fs_neg,
            vs_neg=self.vs_neg,
            sigma2_neg=self.sigma2_neg,
        )

    @classmethod
    def from_lugre(cls, p: LuGreParams) -> StaticFrictionParams:
        """The static part of a LuGre parameter set."""
        neg: dict[str, float | None] = {
            "fc_neg": None, "fs_neg": None, "vs_neg": None, "sigma2_neg": None
        }
        if p.asymmetric:
            neg = {
                "fc_neg": p.fc_negative,
                "fs_neg": p.fs_negative,
                "vs_neg": p.vs_negative,
                "sigma2_neg": p.sigma2_negative,
            }
        return cls(fc=p.fc, fs=p.fs, vs=p.vs, sigma2=p.sigma2, delta=p.delta, **neg)

    def to_dict(self) -> dict[str, float]:
        """Set fields as a dict (``None`` omitted)."""
        return {k: float(v) for k, v in dataclasses.asdict(self).items() if v is not None}

    def as_vector(self) -> FloatArray:
        """Parameters in the order of ``STATIC_VECTOR_ORDER`` (negative side filled in)."""
        fcn, fsn, vsn, s2n = self.side(True)
        return np.array(
            [self.sigma2, self.fc, self.fs, self.vs, self.delta, fcn, fsn, vsn, s2n], float
        )

    @classmethod
    def from_fit_dict(cls, data: Mapping[str, Any], source: str = "fit") -> StaticFrictionParams:
        """Static parameters from a fit-JSON dict (``params`` and ``params_negative``)."""
        par = data.get("params")
        if not isinstance(par, Mapping):
            raise DataError(f"{source}: missing 'params' object")
        try:
            kw: dict[str, Any] = {k: float(par[k]) for k in _SIDE_KEYS}
            kw["delta"] = float(par.get("delta", 2.0))
            neg = data.get("params_negative")
            if neg is not None:
                if not isinstance(neg, Mapping):
                    raise DataError(f"{source}: 'params_negative' must be an object")
                for k in _SIDE_KEYS:
                    kw[f"{k}_neg"] = float(neg[k])
            return cls(**kw)
        except KeyError as exc:
            raise DataError(f"{source}: missing parameter {exc.args[0]!r} in the fit") from None
        except (TypeError, ValueError) as exc:
            raise DataError(f"{source}: invalid static parameters: {exc}") from None


#: Order of :meth:`StaticFrictionParams.as_vector`.
STATIC_VECTOR_ORDER = (
    "sigma2", "fc", "fs", "vs", "delta", "fc_neg", "fs_neg", "vs_neg", "sigma2_neg"
)

