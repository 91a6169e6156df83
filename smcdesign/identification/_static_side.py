"""One velocity side of the static map fit: the vs profile of a constrained linear problem.

For fixed ``vs`` and ``δ`` the magnitude model ``g(a) + σ2 a`` (``a = |v|``) is linear in
``(Fc, Fs − Fc, σ2)``. The Stribeck term may have either sign (``Fs >= Fc``: friction that
falls away from rest, the classical peak; ``Fs < Fc``: friction that *rises* from rest, as on
worm drives and some robot joints), so the feasible set ``Fc, Fs, σ2 >= 0`` is the union of
two cones, each a non-negative problem:

* falling — columns ``(1, E, a)``, ``θ = (Fc, Fs − Fc, σ2) >= 0``;
* rising — columns ``(1, 1 − E, a)``, ``θ = (Fs, Fc − Fs, σ2) >= 0``;

with ``E = exp(−(a/vs)^δ)``. Each is solved exactly by the kernels of
:mod:`~smcdesign.identification._robust_ls` and the better one is kept (``stribeck="either"``),
or only one is allowed. Everything returned is in the natural coordinates
``(Fc, Fs − Fc, σ2)`` (the middle one negative for a rising term).

Also here: the data-support rule of the Stribeck term (:func:`support_floor`,
:func:`isolated_slow_cluster`) — the lowest vs the data can support, and near-zero speeds cut
off from the rest of the data by a wide gap.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import minimize_scalar

from smcdesign.friction import stribeck
from smcdesign.identification._common import FitSolverError
from smcdesign.identification._robust_ls import (
    _L1_LP_MAX_N,
    _huber,
    _huber_nnls,
    _lad_lp,
    _smoothed_l1_nnls,
    _weighted_nnls,
)

__all__: list[str] = []

FloatArray = NDArray[np.float64]

#: cvxpy statuses of a final solve that are accepted (anything else raises); only
#: ``"optimal"`` counts as converged.
_ACCEPTED_STATUS = ("optimal", "optimal_inaccurate")
#: Shapes of the Stribeck term a side may take.
STRIBECK_CHOICES = ("either", "falling", "rising")
#: A supporting speed sees at least this fraction of the Stribeck term's height:
#: ``exp(−(a/vs)^δ) >= 1/2``.
PEAK_FRACTION = 0.5
#: A gap in the sorted distinct speeds wider than this [decades] cuts off the slower speeds
#: below it when they hold fewer than :data:`ISOLATED_FRACTION` of the side's points.
ISOLATED_GAP_DECADES = 1.5
ISOLATED_FRACTION = 0.25


class _SideProblem:
    """Constrained LS / L1 / Huber fit in (Fc, Fs−Fc, σ2) for given vs, δ.

    Data: ``a = |v| > 0``, ``y = sign(v) F`` (magnitudes). Columns are scaled to unit norm
    for conditioning and the residuals are in units of ``scale`` (and of ``robust_scale``
    inside the Huber loss): objectives ``Σ r²``, ``Σ |r|`` or ``Σ huber(r / s, M)``.
    ``stribeck`` chooses the cones searched (module docstring; default ``"falling"``, the
    former ``Fs >= Fc`` problem).

    Two solvers of the same convex problem(s):

    * :meth:`profile` — numpy (the kernels of :mod:`~smcdesign.identification._robust_ls`),
      used for the many evaluations of the vs (δ) search: plain LS exactly (3×3 normal
      equations, or a QR reduction when they are ill-conditioned, then an exact
      non-negative solve by support enumeration); Huber by a safeguarded Newton iteration on
      its piecewise-quadratic model, falling back to iteratively reweighted least squares
      steps, so the objective decreases monotonically to the Huber optimum; L1 exactly as a
      linear programme (scipy/HiGHS) up to ``_L1_LP_MAX_N`` points, above that by IRLS with
      weights ``1 / max(|r|, ε)`` (an ε-smoothed L1; it only *locates* vs).
    * :meth:`solve` — cvxpy, used for the final estimate at the selected vs.
    """

    def __init__(self, a: FloatArray, y: FloatArray, *, loss: str, huber_m: float,
                 solver: str, scale: float, robust_scale: float = 1.0,
                 stribeck: str = "falling"):
        if loss not in ("ls", "l1", "huber"):  # pragma: no cover - internal
            raise ValueError(f"unknown loss {loss!r}")
        if stribeck not in STRIBECK_CHOICES:  # pragma: no cover - internal
            raise ValueError(f"unknown stribeck {stribeck!r}")
        self.a = a
        self.y = y
        self.loss = loss
        self.huber_m = huber_m
        self.solver = solver
        self.scale = scale
        self.robust_scale = robust_scale
        self.stribeck = stribeck
        self.branches = ("falling", "rising") if stribeck == "either" else (stribeck,)
        # last branch θ of profile(), data units, per branch (warm starts)
        self._warm: dict[str, FloatArray] = {}

    # -- shared pieces ------------------------------------------------------------------
    def _design(self, vs: float, delta: float, branch: str) -> tuple[FloatArray, FloatArray]:
        e = stribeck(self.a, 0.0, 1.0, vs, delta)  # the Stribeck term's shape, exp(-|a/vs|^δ)
        mid = e if branch == "falling" else 1.0 - e
        X = np.column_stack([np.ones_like(self.a), mid, self.a])
        norms = np.linalg.norm(X, axis=0)
        norms[norms == 0] = 1.0
        return X, norms

    @staticmethod
    def _natural(th: FloatArray, branch: str) -> FloatArray:
        """Branch coordinates → (Fc, Fs − Fc, σ2)."""
        if branch == "falling":
            return th
        return np.array([th[0] + th[1], -th[1], th[2]])

    def _objective(self, r: FloatArray) -> float:
        """Objective of residuals ``r`` in units of ``scale``."""
        if self.loss == "l1":
            return float(np.sum(np.abs(r)))
        if self.loss == "huber":
            return float(np.sum(_huber(r / self.robust_scale, self.huber_m)))
        return float(np.sum(r**2))

    # -- numpy: profile evaluations -----------------------------------------------------
    def profile(self, vs: float, delta: float) -> tuple[float, FloatArray]:
        """Optimal objective and (Fc, Fs−Fc, σ2) in data units (numpy solver)."""
        best: tuple[float, FloatArray] | None = None
        for branch in self.branches:
            obj, th = self._profile_branch(vs, delta, branch)
            if best is None or obj < best[0]:
                best = (obj, self._natural(th, branch))
        assert best is not None
        return best

    def _profile_branch(self, vs: float, delta: float, branch: str) -> tuple[float, FloatArray]:
        X, norms = self._design(vs, delta, branch)
        Xs = X / norms
        ys = self.y / self.scale
        th_lp = None
        if self.loss == "l1" and self.a.size <= _L1_LP_MAX_N:
            th_lp = _lad_lp(Xs, ys)
        if self.loss == "ls":
            th_s = _weighted_nnls(Xs, ys, None)
        elif th_lp is not None:
            th_s = th_lp
        else:
            th_s = self._irls(Xs, ys, norms, branch)
        th = np.maximum(th_s, 0.0) / norms * self.scale
        self._warm[branch] = th
        return self._objective((X @ th - self.y) / self.scale), th

    def _irls(self, Xs: FloatArray, ys: FloatArray, norms: FloatArray,
              branch: str) -> FloatArray:
        warm = self._warm.get(branch)
        if warm is not None:
            th = warm * norms / self.scale
        else:
            th = _weighted_nnls(Xs, ys, None)
        if self.loss == "huber":
            # threshold in units of `scale`
            return _huber_nnls(Xs, ys, th, self.huber_m * self.robust_scale)
        return _smoothed_l1_nnls(Xs, ys, th)

    # -- cvxpy: final solves --------------------------------------------------------------
    def solve(self, vs: float, delta: float) -> tuple[float, FloatArray]:
        """Optimal objective and (Fc, Fs−Fc, σ2) in data units (cvxpy)."""
        obj, th, _status = self.solve_status(vs, delta)
        return obj, th

    def solve_status(self, vs: float, delta: float) -> tuple[float, FloatArray, str]:
        """:meth:`solve` and the cvxpy status (``"optimal"`` or ``"optimal_inaccurate"``).

        Each allowed branch is a cvxpy problem built with constant data (it is solved once
        per fit stage, and compiling a DPP version of the n-residual Huber problem costs far
        more than building it afresh); the better one is returned. Raises
        :class:`~smcdesign.errors.SolverError` (also a ``FloatingPointError``) when no branch
        returns an accepted status.
        """
        best: tuple[float, FloatArray, str] | None = None
        failed = ""
        for branch in self.branches:
            try:
                obj, th, status = self._solve_branch(vs, delta, branch)
            except FitSolverError as exc:
                failed = str(exc)
                continue
            if best is None or obj < best[0]:
                best = (obj, self._natural(th, branch), status)
        if best is None:
            raise FitSolverError(failed)
        return best

    def _solve_branch(self, vs: float, delta: float,
                      branch: str) -> tuple[float, FloatArray, str]:
        import cvxpy as cp

        X, norms = self._design(vs, delta, branch)
        Xs = X / norms
        ys = self.y / self.scale
        theta = cp.Variable(3, nonneg=True)
        if self.loss == "ls":
            # reduced by QR to 3 residuals (same minimiser, objective differs by a constant)
            q, r = np.linalg.qr(Xs)
            obj = cp.sum_squares(r @ theta - q.T @ ys)
        elif self.loss == "l1":
            obj = cp.norm1(Xs @ theta - ys)
        else:
            rs = self.robust_scale
            obj = cp.sum(cp.huber((Xs / rs) @ theta - ys / rs, self.huber_m))  # type: ignore[arg-type]
        prob = cp.Problem(cp.Minimize(obj))
        prob.solve(solver=self.solver)
        if theta.value is None or prob.status not in _ACCEPTED_STATUS:
            raise FitSolverError(
                f"static fit: cvxpy/{self.solver} failed at vs={vs:g} ({prob.status})"
            )
        th = np.maximum(np.asarray(theta.value, float), 0.0) / norms * self.scale
        return self._objective((X @ th - self.y) / self.scale), th, str(prob.status)


@dataclass(frozen=True)
class _SideFit:
    fc: float
    fs: float
    vs: float
    sigma2: float
    objective: float
    at_edge: bool
    #: whether a constraint is active at the optimum (Fc >= 0, Fs >= 0, σ2 >= 0, and
    #: Fs >= Fc / Fs <= Fc when only one shape is allowed)
    at_bound: bool = False
    #: cvxpy status of the final solve ("profile" for a numpy profile optimum)
    status: str = "profile"
    #: which end of the vs grid the profile optimum sits on: "", "low" or "high"
    edge: str = ""


def _side_fit(sp: _SideProblem, th: FloatArray, vs: float, obj: float,
              edge: str, status: str = "profile") -> _SideFit:
    # a constraint is active when its term contributes < 1e-6 of the largest |force| (the
    # solvers return tiny positive values rather than exact zeros)
    fc, d, s2 = float(th[0]), float(th[1]), float(th[2])
    tol = 1e-6 * sp.scale
    terms = [abs(fc), abs(fc + d), abs(s2) * float(np.max(sp.a))]
    if sp.stribeck != "either":
        terms.append(abs(d))
    return _SideFit(
        fc=fc, fs=fc + d, vs=vs, sigma2=s2, objective=obj, at_edge=bool(edge),
        at_bound=bool(min(terms) <= tol), status=status, edge=edge,
    )


def _profile_side(sp: _SideProblem, delta: float, grid: FloatArray) -> _SideFit:
    """Profile the (numpy) optimum over log vs: grid, then bounded refinement."""
    lg = np.log(grid)
    vals = np.array([sp.profile(float(v), delta)[0] for v in grid])
    k = int(np.argmin(vals))
    edge = "low" if k == 0 else ("high" if k == grid.size - 1 else "")
    lo = lg[max(k - 1, 0)]
    hi = lg[min(k + 1, grid.size - 1)]
    best_lv, best_val = lg[k], vals[k]
    if hi > lo:
        res = minimize_scalar(
            lambda lv: sp.profile(float(np.exp(lv)), delta)[0],
            bounds=(lo, hi),
            method="bounded",
            options={"xatol": 1e-5},
        )
        if res.fun <= best_val:
            best_lv, best_val = float(res.x), float(res.fun)
    vs = float(np.exp(best_lv))
    obj, th = sp.profile(vs, delta)
    return _side_fit(sp, th, vs, obj, edge)


def _final_side(sp: _SideProblem, delta: float, sf: _SideFit) -> _SideFit:
    """The cvxpy solve at the selected vs (the reported estimate)."""
    obj, th, status = sp.solve_status(sf.vs, delta)
    return _side_fit(sp, th, sf.vs, obj, sf.edge, status)


def _side_jacobian(a: FloatArray, fc: float, fs: float, vs: float, s2: float,
                   delta: float) -> tuple[FloatArray, FloatArray]:
    """Model magnitude and its Jacobian w.r.t. (fc, fs, vs, sigma2, delta)."""
    ratio = a / vs
    pw = ratio**delta
    e = np.exp(-pw)
    model = fc + (fs - fc) * e + s2 * a
    with np.errstate(divide="ignore", invalid="ignore"):
        d_delta = -(fs - fc) * e * pw * np.where(ratio > 0, np.log(ratio), 0.0)
    jac = np.column_stack(
        [1.0 - e, e, (fs - fc) * e * pw * delta / vs, a, d_delta]
    )
    return model, jac


# ---------------------------------------------------------------------------------------
# data support of the Stribeck term
# ---------------------------------------------------------------------------------------
def support_floor(a: FloatArray, delta: float, min_speeds: int) -> float:
    """Lowest vs [velocity unit] at which ``min_speeds`` distinct speeds of ``a`` see at
    least :data:`PEAK_FRACTION` of the Stribeck term: ``v_(k) / ln(1/PEAK_FRACTION)^(1/δ)``
    with ``v_(k)`` the k-th slowest distinct speed (0 when there are fewer)."""
    speeds = np.unique(a)
    if speeds.size < min_speeds:
        return 0.0
    return float(speeds[min_speeds - 1] / math.log(1.0 / PEAK_FRACTION) ** (1.0 / delta))


def peak_speeds(a: FloatArray, vs: float, delta: float) -> int:
    """Number of distinct speeds of ``a`` that see at least :data:`PEAK_FRACTION` of the
    Stribeck term at ``vs``."""
    return int(np.unique(a[np.exp(-((a / vs) ** delta)) >= PEAK_FRACTION]).size)


def isolated_slow_cluster(a: FloatArray) -> float:
    """Speed below which the slowest points are cut off from the rest by a gap of more than
    :data:`ISOLATED_GAP_DECADES` decades while holding fewer than :data:`ISOLATED_FRACTION`
    of the points (0 when there is none): near-zero samples whose speed the data do not
    resolve (a velocity estimate at its noise floor), which would otherwise fit a stiction
    spike of their own."""
    speeds = np.unique(a[a > 0])
    if speeds.size < 3:
        return 0.0
    gaps = np.diff(np.log10(speeds))
    cut = 0.0
    for k in np.flatnonzero(gaps > ISOLATED_GAP_DECADES):
        if np.sum(a <= speeds[k]) < ISOLATED_FRACTION * a.size:
            cut = float(speeds[k + 1])
    return cut
