"""Controllers by kind: build any registered controller from a name, options and a context.

:data:`CONTROLLERS` maps a kind name to a :class:`~smcdesign.controllers.base.ControllerKind`
(its typed options and its builder); :func:`build_controller` builds one from the
:class:`~smcdesign.controllers.base.ControllerContext`, i.e. from the *nominal* plant (Ĵ =
``rigid_inertia``, K̂_u = ``actuator_gain``, lead = ``transmission``, friction feedforward =
its ``friction``, the Kalman filter from its frictionless linear model), the sample time, the
computation delay, the DAC limit and the design defaults (λ, η, φ, Kalman tuning).

Registered kinds:

* ``"vgsmc"``: variable-gain SMC, eqs. (12)–(16); options ``pairing`` ("causal" default,
  "literal"), ``K_max``, ``lam``, ``eta``, ``phi``, ``kalman``, ``disturbance_noise``, ``name``;
* ``"smc"``: fixed-gain SMC, eq. (8); options ``K``, ``lam``, ``eta``, ``phi``, ``kalman``,
  ``disturbance_noise``, ``name``;
* ``"pid"``: PID; options ``kp`` (required), ``ki``, ``kd``, ``tf``, ``feedforward``, ``name``.

Every option is typed; unknown kinds, unknown option keys and options of the wrong type raise
``ValueError`` naming them (and listing what is allowed).

**Adding a controller kind** is one new file plus one line here. The file (e.g.
``smcdesign/controllers/mykind.py``) defines the controller (a
:class:`~smcdesign.controllers.base.DiscreteController` subclass; compose the front ends of
:mod:`smcdesign.controllers.frontends` rather than re-deriving θ̂, θ̂̇ or F̂) and a
module-level ``MYKIND_KIND = ControllerKind(summary=..., options=(Option(...), ...),
builder=build)``, where ``build(options, context)`` receives every declared option
(validated, defaults filled in) and a context, and reads the plant only through its declared
quantities. Then add ``"mykind": MYKIND_KIND,`` to :data:`CONTROLLERS`. Nothing else changes:
the closed-loop engine, the analysis and the C export take any ``DiscreteController``.

Examples
--------
>>> from smcdesign.friction import LuGreParams
>>> from smcdesign.plants import linear_stage
>>> plant = linear_stage(mass=2.5, force_constant=8.0, friction=LuGreParams(
...     sigma0=2e6, sigma1=900.0, sigma2=40.0, fc=3.0, fs=4.0, vs=2e-3))
>>> ctx = ControllerContext(plant, T=2e-4, kalman=False)
>>> c = build_controller("vgsmc", {"eta": 0.02}, ctx)
>>> c.name, c.params.lead
('vgsmc', 1.0)
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from smcdesign.controllers.base import (
    REQUIRED,
    ControllerContext,
    ControllerKind,
    DiscreteController,
    Option,
)
from smcdesign.controllers.pid import PID_KIND
from smcdesign.controllers.smc import SMC_KIND, VGSMC_KIND

__all__ = [
    "CONTROLLERS",
    "ControllerContext",
    "ControllerKind",
    "Option",
    "REQUIRED",
    "build_controller",
    "controller_options",
]

#: Registered controller kinds by name (see the module docstring to add one).
CONTROLLERS: dict[str, ControllerKind] = {
    "vgsmc": VGSMC_KIND,
    "smc": SMC_KIND,
    "pid": PID_KIND,
}


def _kind(kind: object) -> ControllerKind:
    if not isinstance(kind, str) or kind not in CONTROLLERS:
        raise ValueError(
            f"unknown controller kind {kind!r}; known kinds: {', '.join(sorted(CONTROLLERS))}"
        )
    return CONTROLLERS[kind]


def controller_options(kind: str) -> tuple[Option, ...]:
    """The options a controller kind accepts (``ValueError`` for an unknown kind)."""
    return _kind(kind).options


def build_controller(kind: str, options: Mapping[str, Any],
                     context: ControllerContext) -> DiscreteController:
    """Build a registered controller.

    Parameters
    ----------
    kind : str
        A key of :data:`CONTROLLERS` (``"vgsmc"``, ``"smc"``, ``"pid"``, ...).
    options : mapping
        The kind's options (see the module docstring); omitted ones take their defaults,
        most of which are the context's design values.
    context : ControllerContext
        The nominal plant, T [s], delay [samples], DAC limit [V] and design defaults.

    Returns
    -------
    DiscreteController

    Raises
    ------
    ValueError
        Unknown kind (the known ones are listed), unknown option key (the allowed ones are
        listed), an option of the wrong type or out of range (named).
    TypeError
        ``context`` is not a :class:`ControllerContext`.
    """
    return _kind(kind).build(kind, options, context)
