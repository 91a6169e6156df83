"""Plausibility checks of identification data and fitted parameters.

A fit that the data cannot support is refused with a :class:`~smcdesign.errors.FitError`
whose message is one line giving the reason (and the file, column and row where that
applies), instead of writing a fit of nonsense. The estimators call these checks from their
``fit`` methods: :class:`~smcdesign.identification.StaticFrictionFit` and
:class:`~smcdesign.identification.DriveFit`.

Before fitting (:func:`static_data_problems`, :func:`drive_data_problems`):

* values beyond ±:data:`MAX_ABS` (1e12) in SI units (a unit or ``--scale`` mistake, or
  garbage such as ±1e308; time stamps are checked by the estimators' own time checks);
* the same data in the velocity (position) and force columns;
* an all-zero force (torque) record;
* static map: fewer than :data:`MIN_DISTINCT_SPEEDS` distinct speeds on a velocity side —
  also for a symmetric fit, which assumes an odd map and needs both directions to say so
  — and a force that opposes the velocity in most rows of a side (friction has the sign of
  the velocity: a reversed sign convention);
* drive: a position that never changes (no sliding).

After fitting (:func:`static_result_problems`, :func:`drive_result_problems`):

* static map: a level on its bound 0 (Fs, Fc, σ2), Fs = Fc when only one shape of the
  Stribeck term is allowed, a stiction peak the data do not support (vs on the lowest
  value at which enough distinct speeds see the term, or on the fastest speed), δ on the
  edge of its grid;
* drive: inertia ≤ 0, viscous or Coulomb level < 0 (only for a full-rank solution: a
  rank-deficient one already says so in its ``success`` and ``message``).

``fit(data, force=True)`` turns each refusal into an
:class:`~smcdesign.identification.IdentificationWarning`; the reasons are listed in the
estimator's ``forced_`` attribute and appended to the result's ``message``
(``"...; forced: <reason>; <reason>"``), and the CLI (``--force``) writes them into the fit
JSON as ``"forced": ["<reason>", ...]``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from smcdesign._core.validate import fmt
from smcdesign.errors import FitError
from smcdesign.identification._common import warn
from smcdesign.identification.data import MeasuredData, as_measured

__all__ = [
    "MAX_ABS",
    "MIN_DISTINCT_SPEEDS",
    "BOUND_TOLERANCE",
    "FitGuard",
    "static_data_problems",
    "static_result_problems",
    "drive_data_problems",
    "drive_result_problems",
    "quantization_step",
]

FloatArray = NDArray[np.float64]

#: Largest magnitude of a measured value in SI units [m, rad, m/s, rad/s, N, N·m].
MAX_ABS = 1e12
#: Fewest distinct speeds on a velocity side of a static map.
MIN_DISTINCT_SPEEDS = 3
#: A fitted term is "on its bound 0" when it contributes less than this fraction of the
#: largest measured |force| (the solvers return small positive values, not exact zeros: a
#: few 1e-6 of the force scale; a real Coulomb level is far above 1e-4 of the breakaway).
BOUND_TOLERANCE = 1e-4

#: Hint appended to a refusal.
_HINT = "force=True (CLI --force) fits anyway"


# ---------------------------------------------------------------------------------------
# the guard used by the estimators' fit methods
# ---------------------------------------------------------------------------------------
class FitGuard:
    """Runs the checks around ``Estimator.fit`` and refuses (or, forced, records).

    ::

        guard = FitGuard("static fit", force)
        md = guard.before(self, data, static_data_problems)
        super().fit(md)
        guard.after(self, static_result_problems)
    """

    def __init__(self, what: str, force: bool) -> None:
        self.what = what
        self.force = bool(force)
        self.forced: list[str] = []

    def before(self, est: Any, data: MeasuredData | Mapping[str, ArrayLike],
               problems: Callable[[Any, MeasuredData], list[str]]) -> MeasuredData:
        """Validate as ``Estimator.fit`` does (options, then data), then the data checks.

        Discards the previous fit's attributes first (a refused refit leaves none behind).
        """
        for name in (*est._fitted_attributes(), "forced_"):
            est.__dict__.pop(name, None)
        est._check_options()
        md = as_measured(data, est._signals)
        est._validate(md)
        self._judge(problems(est, md))
        return md

    def after(self, est: Any, problems: Callable[[Any, Any], list[str]]) -> None:
        """Check the fitted result; on refusal discard the fitted attributes and raise."""
        try:
            self._judge(problems(est, est.result_))
        except FitError:
            for name in est._fitted_attributes():
                est.__dict__.pop(name, None)
            raise
        if self.forced:
            result = est.result_
            note = "; ".join(self.forced)
            message = f"{result.message}; forced: {note}" if result.message else (
                f"forced: {note}")
            est.result_ = dataclasses.replace(result, message=message)
        est.forced_ = list(self.forced)

    def _judge(self, problems: list[str]) -> None:
        if not problems:
            return
        if not self.force:
            more = f" (and {len(problems) - 1} more)" if len(problems) > 1 else ""
            raise FitError(f"{self.what} refused: {problems[0]}{more}; {_HINT}")
        for p in problems:
            warn(f"{self.what}: forced despite: {p}")
        self.forced.extend(problems)


# ---------------------------------------------------------------------------------------
# data checks
# ---------------------------------------------------------------------------------------
def _magnitude(md: MeasuredData, roles: tuple[str, ...]) -> list[str]:
    out = []
    for role in roles:
        x = md[role]
        big = np.flatnonzero(np.abs(x) > MAX_ABS)
        if big.size:
            i = int(big[0])
            more = f" ({big.size} such rows)" if big.size > 1 else ""
            out.append(
                f"{md.where(role)}: {md.row(i)} is {fmt(x[i])}, beyond ±{MAX_ABS:g} in SI "
                f"units{more} (wrong unit or --scale?)"
            )
    return out


def _identical(md: MeasuredData, a: str, b: str) -> list[str]:
    if np.array_equal(md[a], md[b]):
        return [f"{md.where(a)} and column {md.names.get(b, b)!r} ({b}) hold the same "
                f"values: the same column given for {a} and {b}?"]
    return []


def _all_zero(md: MeasuredData, role: str) -> list[str]:
    if not np.any(md[role]):
        return [f"{md.where(role)}: every value is zero: there is no {role} to fit"]
    return []


def static_data_problems(est: Any, md: MeasuredData) -> list[str]:
    """Why constant-velocity data cannot give a static map (empty: none)."""
    problems = _magnitude(md, ("velocity", "force"))
    problems += _identical(md, "velocity", "force")
    problems += _all_zero(md, "force")
    v, f = md["velocity"], md["force"]
    for name, sel in (("positive", v > 0), ("negative", v < 0)):
        speeds = np.unique(np.abs(v[sel])).size
        if speeds < MIN_DISTINCT_SPEEDS:
            why = ("an asymmetric fit needs" if getattr(est, "asymmetric", False) else
                   "a symmetric fit assumes an odd map and needs both directions, with")
            problems.append(
                f"{md.where('velocity')}: {speeds} distinct {name} speed(s); {why} at least "
                f"{MIN_DISTINCT_SPEEDS} distinct speeds on each side"
            )
            continue
        prod = v[sel] * f[sel]
        opposed = int(np.sum(prod < 0))
        if np.any(f[sel]) and opposed > prod.size / 2:
            problems.append(
                f"{md.where('force')}: the force opposes the velocity in {opposed} of "
                f"{prod.size} rows with {name} velocity (friction has the sign of the "
                "velocity: reversed sign convention?)"
            )
    return problems


def drive_data_problems(est: Any, md: MeasuredData) -> list[str]:
    """Why a trajectory cannot give drive parameters (empty: none)."""
    problems = _magnitude(md, ("position", "force"))
    problems += _identical(md, "position", "force")
    problems += _all_zero(md, "force")
    x = md["position"]
    span = float(np.max(x) - np.min(x)) if x.size else 0.0
    if span <= 1e-9 * float(np.max(np.abs(x), initial=0.0)):
        problems.append(
            f"{md.where('position')}: the position never changes (range {fmt(span)}): no "
            "sliding, nothing to fit"
        )
    return problems


# ---------------------------------------------------------------------------------------
# result checks
# ---------------------------------------------------------------------------------------
def static_result_problems(est: Any, result: Any) -> list[str]:
    """Why a fitted static map is not a friction map the data support (empty: none).

    Per side: a level on its bound 0 (Fs: no friction; Fc: no friction at speed but the
    viscous part; σ2: the map is not viscous at all), Fs = Fc when only one shape of the
    Stribeck term was allowed, vs on the floor of the speeds supporting it (a peak fitted
    to fewer than ``min_peak_speeds`` distinct speeds) or on the fastest speed (the drop is
    not in the data), and δ on the edge of its grid.
    """
    v = np.asarray(result.velocity, float)
    f = np.asarray(result.force, float)
    p = result.params
    support = getattr(result, "support", None) or {}
    sides = [("positive side", "positive", False, v > 0),
             ("negative side", "negative", True, v < 0)]
    if not p.asymmetric:
        sides = [("map", "map", False, np.ones(v.size, bool))]
    problems = []
    for label, key, negative, sel in sides:
        if not np.any(sel):
            continue
        tol = BOUND_TOLERANCE * float(np.max(np.abs(f[sel]), initial=0.0))
        fc, fs, vs, s2 = p.side(negative)
        vmax = float(np.max(np.abs(v[sel])))
        suffix = "_neg" if negative and p.asymmetric else ""
        if fs <= tol:
            problems.append(f"{label}: fs{suffix} = {fs:.4g} is on its bound "
                            "0: the data show no friction")
            continue
        if fc + s2 * vmax <= tol:
            problems.append(
                f"{label}: fc{suffix} = {fc:.4g} and sigma2{suffix} = "
                f"{s2:.4g} are both on their bound 0: the friction would vanish at speed"
            )
            continue
        for name, val in ((f"fc{suffix}", fc), (f"sigma2{suffix}", s2 * vmax)):
            if val <= tol:
                shown = fc if name.startswith("fc") else s2
                problems.append(f"{label}: {name} = {shown:.4g} is on its bound 0")
        side = support.get(key, {}) if isinstance(support, Mapping) else {}
        allowed = support.get("stribeck_allowed", "either") if isinstance(
            support, Mapping) else "either"
        if allowed != "either" and abs(fs - fc) <= tol:
            problems.append(
                f"{label}: fs{suffix} = fc{suffix} = {fc:.4g}: the Stribeck term is on its "
                f"bound (only a {allowed} term allowed)"
            )
            continue
        if abs(fs - fc) <= tol:
            continue  # no Stribeck term: vs plays no part
        edge = side.get("vs_edge", "")
        if edge == "low":
            problems.append(
                f"{label}: stiction peak not supported by the data: vs{suffix} = {vs:.4g} "
                f"sits on the lowest value at which {support.get('min_peak_speeds', 2)} "
                f"distinct speeds see half of the Stribeck term (slowest speed "
                f"{side.get('slowest_speed', float('nan')):.4g}); fs{suffix} = {fs:.4g} is "
                "extrapolated (measure slower speeds, or fix the map)"
            )
        elif edge == "high":
            problems.append(
                f"{label}: vs{suffix} = {vs:.4g} sits on the fastest speed: the Stribeck "
                "drop is not in the data (measure faster speeds)"
            )
    if isinstance(support, Mapping) and support.get("delta_edge"):
        problems.append(f"delta = {p.delta:.4g} is on the edge of its search grid "
                        "(0.5 … 4): the data do not resolve the Stribeck exponent (fix it)")
    return problems


def drive_result_problems(est: Any, result: Any) -> list[str]:
    """Why fitted drive parameters are not physical (empty: none).

    A rank-deficient solution (``result.success`` False) is not judged here: its message
    already says which parameters the data do not separate.
    """
    if not result.success:
        return []
    p = result.params
    problems = []
    if not p["inertia"] > 0:
        problems.append(f"inertia = {p['inertia']:.4g} kg·m² is not > 0")
    if p["viscous"] < 0:
        problems.append(f"viscous = {p['viscous']:.4g} N·m·s/rad is < 0")
    for key in ("coulomb", "coulomb_neg"):
        if key in p and p[key] < 0:
            problems.append(f"{key} = {p[key]:.4g} N·m is < 0")
    return problems


def quantization_step(x: ArrayLike) -> float | None:
    """The step of a quantized signal (an encoder's count) or ``None`` when not quantized.

    The smallest positive difference ``q`` between distinct values is the step when every
    value lies on the grid ``x[0] + k·q`` (to 1 % of a step) and the signal takes at least
    two distinct values.
    """
    xx = np.asarray(x, float)
    u = np.unique(xx)
    if u.size < 2:
        return None
    q = float(np.min(np.diff(u)))
    if not q > 0:
        return None
    k = (u - u[0]) / q
    if np.max(np.abs(k - np.round(k))) > 0.01:
        return None
    return q
