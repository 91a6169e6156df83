"""One velocity side of the static map fit: the vs profile of a constrained linear problem.

For fixed ``vs`` and ``δ`` the magnitude model ``g(a) + σ2 a`` (``a = |v|``) is linear in
``(Fc, Fs − Fc, σ2)``. The Stribeck term may have either sign (``Fs >= Fc``: friction that
falls away from rest, the classical peak; ``Fs < Fc``: friction that *rises* from rest, as on
worm drives and some robot joints). Each shape allowed alone is a non-negative problem (a
cone):

* falling — columns ``(1, E, a)``, ``θ = (Fc, Fs − Fc, σ2) >= 0``;
* rising — columns ``(1, 1 − E, a)``, ``θ = (Fs, Fc − Fs, σ2) >= 0``;

with ``E = exp(−(a/vs)^δ)``; their union, either sign (``stribeck="either"``), is the
feasible set ``Fc, Fs, σ2 >= 0`` itself, again one convex cone: columns ``(1 − E, E, a)``,
``θ = (Fc, Fs, σ2) >= 0`` (the model is ``Fc (1 − E) + Fs E + σ2 a``). So every case is one
non-negative problem, solved exactly by the kernels of
:mod:`~smcdesign.identification._robust_ls` (a former version solved the two cones of
"either" separately and kept the better: the same optimum at twice the cost). Everything
returned is in the natural coordinates ``(Fc, Fs − Fc, σ2)`` (the middle one negative for a
rising term).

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
    _huber_nnls_until,
    _lad_lp,
    _smoothed_l1_nnls,
    _weighted_nnls,
)

__all__: list[str] = []

FloatArray = NDArray[np.float64]

#: cvxpy statuses of a final solve that are accepted (anything else raises); only
#: ``"optimal"`` counts as converged.
_ACCEPTED_STATUS = ("optimal", "optimal_inaccurate")
#: Grid cells on each side of the previous stage's vs that a later stage of a robust fit
#: evaluates first (:func:`_profile_side`).
BRACKET_CELLS = 2
#: Robust final solves of more points than this are reduced to the points near the loss's
#: kink (:meth:`_SideProblem._solve_reduced`); below, the full cvxpy problem is cheap.
_REDUCE_MIN_N = 500
#: Points within this fraction of the Huber threshold (L1: of the median |residual|) of the
#: kink keep the exact loss in the reduced solve; the numpy optimum is accurate to far less.
_ZONE_BAND = 0.01
#: The reduction is not worth it when more than this fraction of points is near the kink.
_REDUCE_MAX_EXACT = 0.25
#: Slack of the zone check (residuals in units of the robust scale): cvxpy's tolerances.
_ZONE_TOL = 1e-7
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
        # last θ of profile(), data units, per cone (warm starts)
        self._warm: dict[str, FloatArray] = {}
        # profile evaluations done, by (vs, δ, cone): the search revisits its best point
        # (the refinement's end, the final solve's zones)
        self._done: dict[tuple[float, float, str], tuple[float, FloatArray]] = {}

    # -- shared pieces ------------------------------------------------------------------
    def _design(self, vs: float, delta: float, branch: str) -> tuple[FloatArray, FloatArray]:
        e = stribeck(self.a, 0.0, 1.0, vs, delta)  # the Stribeck term's shape, exp(-|a/vs|^δ)
        if branch == "either":
            X = np.column_stack([1.0 - e, e, self.a])
        else:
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
        if branch == "either":
            return np.array([th[0], th[1] - th[0], th[2]])
        return np.array([th[0] + th[1], -th[1], th[2]])

    def _objective(self, r: FloatArray) -> float:
        """Objective of residuals ``r`` in units of ``scale``."""
        if self.loss == "l1":
            return float(np.sum(np.abs(r)))
        if self.loss == "huber":
            return float(np.sum(_huber(r / self.robust_scale, self.huber_m)))
        return float(np.sum(r**2))

    # -- numpy: profile evaluations -----------------------------------------------------
    def profile(self, vs: float, delta: float,
                above: float | None = None) -> tuple[float, FloatArray]:
        """Optimal objective and (Fc, Fs−Fc, σ2) in data units (numpy solver).

        ``above``: the caller only needs the value if it is at most this (a search's best
        so far); a robust solve stops as soon as its optimum provably exceeds it and returns
        ``inf`` with the current θ (see :func:`~smcdesign.identification._robust_ls.
        _huber_nnls_until`).
        """
        obj, th = self._profile_branch(vs, delta, self.stribeck, above)
        return obj, self._natural(th, self.stribeck)

    def _profile_branch(self, vs: float, delta: float, branch: str,
                        above: float | None = None) -> tuple[float, FloatArray]:
        done = self._done.get((vs, delta, branch))
        if done is not None:
            return done[0], done[1].copy()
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
            th_s, pruned = self._irls(Xs, ys, norms, branch, above)
            if pruned:
                self._warm[branch] = np.maximum(th_s, 0.0) / norms * self.scale
                return math.inf, self._warm[branch].copy()
        th = np.maximum(th_s, 0.0) / norms * self.scale
        self._warm[branch] = th
        obj = self._objective((X @ th - self.y) / self.scale)
        self._done[(vs, delta, branch)] = (obj, th.copy())
        return obj, th

    def warm_start(self, vs: float, delta: float) -> None:
        """Start the next profile evaluations from the solution at ``vs`` (evaluated)."""
        done = self._done.get((vs, delta, self.stribeck))
        if done is not None:
            self._warm[self.stribeck] = done[1].copy()

    def _irls(self, Xs: FloatArray, ys: FloatArray, norms: FloatArray, branch: str,
              above: float | None) -> tuple[FloatArray, bool]:
        warm = self._warm.get(branch)
        if warm is not None:
            th = warm * norms / self.scale
        else:
            th = _weighted_nnls(Xs, ys, None)
        if self.loss == "huber":
            # threshold in units of `scale`; the kernel's objective is rs² × ours
            rs = self.robust_scale
            return _huber_nnls_until(Xs, ys, th, self.huber_m * rs,
                                     None if above is None else rs * rs * above)
        return _smoothed_l1_nnls(Xs, ys, th, above)

    # -- cvxpy: final solves --------------------------------------------------------------
    def solve(self, vs: float, delta: float) -> tuple[float, FloatArray]:
        """Optimal objective and (Fc, Fs−Fc, σ2) in data units (cvxpy)."""
        obj, th, _status = self.solve_status(vs, delta)
        return obj, th

    def solve_status(self, vs: float, delta: float) -> tuple[float, FloatArray, str]:
        """:meth:`solve` and the cvxpy status (``"optimal"`` or ``"optimal_inaccurate"``).

        The problem is built in cvxpy with constant data (it is solved once per fit stage,
        and compiling a DPP version of the n-residual Huber problem costs far more than
        building it afresh). Raises :class:`~smcdesign.errors.SolverError` (also a
        ``FloatingPointError``) when cvxpy does not return an accepted status.
        """
        obj, th, status = self._solve_branch(vs, delta, self.stribeck)
        return obj, self._natural(th, self.stribeck), status

    def _solve_branch(self, vs: float, delta: float,
                      branch: str) -> tuple[float, FloatArray, str]:
        X, norms = self._design(vs, delta, branch)
        Xs = X / norms
        ys = self.y / self.scale
        if self.loss != "ls" and self.a.size > _REDUCE_MIN_N:
            reduced = self._solve_reduced(Xs, ys, vs, delta, branch)
            if reduced is not None:
                th_s, status = reduced
                th = th_s / norms * self.scale
                return self._objective((X @ th - self.y) / self.scale), th, status
        th_s, status = self._cvxpy(Xs, ys, vs, None)
        th = th_s / norms * self.scale
        return self._objective((X @ th - self.y) / self.scale), th, status

    def _cvxpy(self, Xs: FloatArray, ys: FloatArray, vs: float,
               zones: tuple[NDArray[np.bool_], NDArray[np.bool_], FloatArray] | None,
               ) -> tuple[FloatArray, str]:
        """cvxpy solve of the branch problem on scaled columns ``Xs``, data ``ys``.

        ``zones`` = (exact, quadratic, sign): only the points ``exact`` keep the loss
        itself; of the others, ``quadratic`` ones enter as squares (the Huber loss inside
        its threshold) and the rest linearly with their ``sign`` (L1, or the Huber loss
        beyond it) — the loss's own pieces, so the objective equals the full one wherever
        each point stays in its zone (see :meth:`_solve_reduced`).
        """
        import cvxpy as cp

        theta = cp.Variable(3, nonneg=True)
        m = self.huber_m
        if self.loss == "ls":
            # reduced by QR to 3 residuals (same minimiser, objective differs by a constant)
            q, r = np.linalg.qr(Xs)
            obj = cp.sum_squares(r @ theta - q.T @ ys)
        else:
            rs = self.robust_scale if self.loss == "huber" else 1.0
            A, b = Xs / rs, ys / rs
            if zones is None:
                exact = np.ones(b.size, bool)
                quad = np.zeros(b.size, bool)
                sign = np.zeros(b.size)
            else:
                exact, quad, sign = zones
            terms = []
            if exact.any():
                res = A[exact] @ theta - b[exact]
                terms.append(cp.norm1(res) if self.loss == "l1"
                             else cp.sum(cp.huber(res, m)))  # type: ignore[arg-type]
            if quad.any():
                q, r = np.linalg.qr(A[quad])
                terms.append(cp.sum_squares(r @ theta - q.T @ b[quad]))
            lin = ~exact & ~quad
            if lin.any():
                weight = 2.0 * m if self.loss == "huber" else 1.0
                terms.append(weight * ((sign[lin] @ A[lin]) @ theta))
            obj = cp.sum(cp.hstack(terms)) if len(terms) > 1 else terms[0]
        prob = cp.Problem(cp.Minimize(obj))
        prob.solve(solver=self.solver)
        if theta.value is None or prob.status not in _ACCEPTED_STATUS:
            raise FitSolverError(
                f"static fit: cvxpy/{self.solver} failed at vs={vs:g} ({prob.status})"
            )
        return np.maximum(np.asarray(theta.value, float), 0.0), str(prob.status)

    def _solve_reduced(self, Xs: FloatArray, ys: FloatArray, vs: float, delta: float,
                       branch: str) -> tuple[FloatArray, str] | None:
        """The robust (L1 or Huber) problem solved by cvxpy with the points far from the
        loss's kink reduced to their piece; ``None`` when the zones do not hold.

        The zones come from the numpy solution of the same problem (:meth:`profile`): a
        point whose residual is farther than :data:`_ZONE_BAND` from the kink (0 for L1,
        ±M for Huber) enters as its piece — a square inside, a linear term with its sign
        outside — and is accumulated into 3 columns; the few points near the kink keep the
        loss itself. The reduced objective is convex and equals the full one wherever every
        point stays in its zone, and the pieces meet the loss with the same derivative at
        the kink, so a cvxpy optimum that keeps every point in its zone satisfies the
        optimality conditions of the full problem: it is the full problem's optimum (same
        minimiser, same status), for the cost of a 3-variable solve. Otherwise the caller
        solves the full problem.
        """
        _obj, th_np = self._profile_branch(vs, delta, branch)
        norms = self._design(vs, delta, branch)[1]
        rs = self.robust_scale if self.loss == "huber" else 1.0
        r = (Xs @ (th_np * norms / self.scale) - ys) / rs
        kink = self.huber_m if self.loss == "huber" else 0.0
        dist = np.abs(r) - kink
        exact = np.abs(dist) <= _ZONE_BAND * max(kink, float(np.median(np.abs(r))))
        quad = ~exact & (dist < 0) if self.loss == "huber" else np.zeros(r.size, bool)
        sign = np.sign(r)
        if np.count_nonzero(exact) > _REDUCE_MAX_EXACT * r.size:
            return None
        try:
            th_s, status = self._cvxpy(Xs, ys, vs, (exact, quad, sign))
        except FitSolverError:  # e.g. unbounded: the zones are far off
            return None
        r_new = (Xs @ th_s - ys) / rs
        tol = _ZONE_TOL * max(kink, 1.0)
        lin = ~exact & ~quad
        held = (np.all(np.abs(r_new[quad]) <= kink + tol)
                and np.all(sign[lin] * r_new[lin] >= kink - tol))
        return (th_s, status) if held else None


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


def _profile_side(sp: _SideProblem, delta: float, grid: FloatArray,
                  around: float | None = None) -> _SideFit:
    """Profile the (numpy) optimum over log vs: grid, then bounded refinement.

    ``around``: a vs the optimum is expected near (that of the previous stage of a robust
    fit): only the :data:`BRACKET_CELLS` grid points on each side of it are evaluated,
    and the whole grid when the best of them is at the end of that bracket (the optimum
    may lie beyond it).

    Only the grid's argmin matters (the refinement brackets it), so each grid evaluation
    is told the best value so far and stops once its optimum is provably above it (value
    ``inf``; :meth:`_SideProblem.profile`): the argmin is that of the fully evaluated grid.
    That prunes most when the best is found early, so a bracket is swept outward from the
    previous stage's vs. (For the whole grid, neither a start at the least-squares argmin
    nor every other point first paid: the pruning they add costs as much in iterations.)
    """
    lg = np.log(grid)
    vals = np.full(grid.size, np.inf)
    seen = np.zeros(grid.size, bool)
    if around is not None and around > 0:
        k0 = int(np.argmin(np.abs(lg - math.log(around))))
        lo_k, hi_k = max(k0 - BRACKET_CELLS, 0), min(k0 + BRACKET_CELLS, grid.size - 1)
        _sweep(sp, delta, grid, vals, seen, lo_k, hi_k, k0)
        k = int(np.argmin(vals))
        if (k == lo_k and lo_k > 0) or (k == hi_k and hi_k < grid.size - 1):
            _sweep(sp, delta, grid, vals, seen, 0, grid.size - 1, k)
    else:
        _sweep(sp, delta, grid, vals, seen, 0, grid.size - 1, 0)
    k = int(np.argmin(vals))
    edge = "low" if k == 0 else ("high" if k == grid.size - 1 else "")
    # the refinement starts from the best grid point's solution (not the last one's)
    sp.warm_start(float(grid[k]), delta)
    lo = lg[max(k - 1, 0)]
    hi = lg[min(k + 1, grid.size - 1)]
    best_lv, best_val = lg[k], vals[k]
    if hi > lo:
        done = [float(grid[k])]

        def at(lv: float) -> float:
            # start from the solution at the nearest vs solved so far
            vs = float(np.exp(lv))
            sp.warm_start(min(done, key=lambda d: abs(math.log(d) - lv)), delta)
            done.append(vs)
            return sp.profile(vs, delta)[0]

        res = minimize_scalar(
            at,
            bounds=(lo, hi),
            method="bounded",
            options={"xatol": 1e-5},
        )
        if res.fun <= best_val:
            best_lv, best_val = float(res.x), float(res.fun)
    vs = float(np.exp(best_lv))
    obj, th = sp.profile(vs, delta)
    return _side_fit(sp, th, vs, obj, edge)


def _sweep(sp: _SideProblem, delta: float, grid: FloatArray, vals: FloatArray,
           seen: NDArray[np.bool_], lo_k: int, hi_k: int, start: int) -> None:
    """Evaluate the unseen grid points ``lo_k..hi_k`` into ``vals``, outward from ``start``
    (up, then down; each warm-started from its neighbour, both halves from ``start``)."""
    for part in (range(start, hi_k + 1), range(start - 1, lo_k - 1, -1)):
        sp.warm_start(float(grid[start]), delta)
        for j in part:
            if not seen[j]:
                vals[j] = sp.profile(float(grid[j]), delta, _best(vals))[0]
                seen[j] = True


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


def _best(vals: FloatArray) -> float | None:
    """The lowest value found so far (None before the first)."""
    best = float(np.min(vals))
    return best if math.isfinite(best) else None
