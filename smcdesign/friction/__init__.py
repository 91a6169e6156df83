"""Friction models: one interface (:class:`FrictionModel`), one Stribeck map, one file per model.

Models are registered by name in :data:`MODELS` (the config's ``[rig.friction] model``):
a new model is one file (a parameter dataclass + a :class:`FrictionModel` subclass) and one
line here. :func:`friction_from_dict` builds any registered model from a config table.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from smcdesign.friction.base import (
    UNCERTAIN_FIELDS,
    FrictionModel,
    FrictionParams,
    FrictionResponse,
    MassResponse,
    validate_time_series,
)
from smcdesign.friction.dahl import Dahl, DahlParams, dahl_rhs
from smcdesign.friction.gms import GMS, GMSParams, gms_rhs
from smcdesign.friction.lugre import (
    DE_WIT_1995,
    PARAM_VECTOR_ORDER,
    LuGre,
    LuGreDiagnostics,
    LuGreParams,
    LuGrePassivityWarning,
    lugre_rhs,
    stribeck_expr,
)
from smcdesign.friction.stribeck import StribeckSide, steady_state_map, stribeck

#: Registered friction models by config name.
MODELS: dict[str, type[FrictionModel]] = {
    "lugre": LuGre,
}
MODELS["dahl"] = Dahl
MODELS["gms"] = GMS

__all__ = [
    "UNCERTAIN_FIELDS",
    "FrictionModel",
    "FrictionParams",
    "FrictionResponse",
    "MassResponse",
    "validate_time_series",
    "LuGreParams",
    "LuGre",
    "LuGreDiagnostics",
    "LuGrePassivityWarning",
    "lugre_rhs",
    "stribeck_expr",
    "DE_WIT_1995",
    "PARAM_VECTOR_ORDER",
    "DahlParams",
    "Dahl",
    "dahl_rhs",
    "GMSParams",
    "GMS",
    "gms_rhs",
    "StribeckSide",
    "stribeck",
    "steady_state_map",
    "MODELS",
    "friction_from_dict",
    "as_friction_model",
]


def friction_from_dict(data: Mapping[str, Any]) -> FrictionModel:
    """Build a registered model from ``{"model": name, **params}`` (``model`` defaults to
    ``"lugre"``). Unknown model names and parameter keys raise ``ValueError`` naming them.

    Examples
    --------
    >>> friction_from_dict({"model": "lugre", "sigma0": 1e5, "sigma1": 316.2, "sigma2": 0.4,
    ...                     "fc": 1.0, "fs": 1.5, "vs": 1e-3}).kind
    'lugre'
    """
    if not isinstance(data, Mapping):
        raise ValueError(f"friction must be a table, got {data!r}")
    d = dict(data)
    name = d.pop("model", "lugre")
    if not isinstance(name, str) or name not in MODELS:
        raise ValueError(
            f"unknown friction model {name!r}; known models: {', '.join(sorted(MODELS))}"
        )
    modulation = d.pop("modulation", None)
    cls = MODELS[name]
    model = cls(cls.params_type.from_dict(d))  # type: ignore[attr-defined]
    if modulation is not None:  # a ModulatedFriction's to_dict (friction/modulated.py)
        from smcdesign.friction.modulated import Modulation, modulate

        return modulate(model, Modulation.from_dict(modulation))
    return model


def as_friction_model(friction: Any) -> FrictionModel:
    """A :class:`FrictionModel` from a model, a parameter object of a registered model, or a
    config mapping."""
    if isinstance(friction, FrictionModel):
        return friction
    if isinstance(friction, Mapping):
        return friction_from_dict(friction)
    for cls in MODELS.values():
        if isinstance(friction, cls.params_type):
            return cls(friction)
    raise TypeError(
        f"friction must be a FrictionModel or the parameters of one of "
        f"{', '.join(sorted(MODELS))}, got {type(friction).__name__}"
    )
