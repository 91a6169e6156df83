"""Point estimate of the static map: the vs (and δ) profile and the robust scale iteration.

:func:`fit_core` is the numerical core of :class:`~smcdesign.identification.static.
StaticFrictionFit` (which adds the data-support rule, the standard errors and the
bootstrap). Per velocity side, vs is profiled on a log grid and refined by a bounded scalar
minimisation (:func:`~smcdesign.identification._static_side._profile_side`), δ likewise in
an outer loop when it is fitted; the estimate at the selected vs (and δ) is a cvxpy solve.

Least squares: one profile per side. Robust (Huber): the least-absolute-deviations fit is
the start and its residual MAD the first scale; the Huber fit is repeated with the MAD of
its residuals until that scale settles (within 5 %, at most :data:`_SCALE_ITERATIONS`).
The L1 stage searches the whole vs grid; each Huber stage first evaluates the grid points
in a bracket around the previous stage's vs, and the whole grid when its best point is at
the end of the bracket.

With ``stribeck="either"`` every stage searches both signs of the Stribeck term (one
non-negative problem, see :mod:`~smcdesign.identification._static_side`) at every vs it
evaluates: deciding the sign once (from the least-squares profile) is not safe — outliers
at the slowest speeds can fake a stiction peak that only the robust loss sees through.

Cost (issue 11): a robust grid evaluation stops as soon as its optimum is provably above
the best grid value so far (only the argmin is refined), the refinement starts from the
best grid point's solution, and no vs is solved twice; the estimate is that of solving
every grid point to convergence (tests/identification/test_static_reference.py).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import minimize_scalar

from smcdesign.identification._robust_ls import _residual_scale
from smcdesign.identification._static_params import StaticFrictionParams
from smcdesign.identification._static_side import (
    _final_side,
    _profile_side,
    _side_jacobian,
    _SideFit,
    _SideProblem,
    support_floor,
)

__all__: list[str] = []

FloatArray = NDArray[np.float64]

#: Iterations of the robust residual scale (MAD of the current Huber fit).
_SCALE_ITERATIONS = 6
#: δ grid of the outer search when δ is fitted.
_DELTA_GRID = (0.5, 0.75, 1.0, 1.5, 2.0, 2.5, 3.0, 4.0)


@dataclass(frozen=True)
class _CoreFit:
    """Point estimate of :func:`fit_core`.

    ``sides``: per side the row mask and the final fit; ``robust_scales``: the Huber residual
    scale of each side in data units (the largest |force| without ``robust``);
    ``delta_at_edge``: δ at the edge of its grid (``fit_delta``); ``scale_settled``: whether
    the robust residual scale settled (always True without ``robust``).
    """

    params: StaticFrictionParams
    sides: list[tuple[NDArray[np.bool_], _SideFit]]
    delta: float
    robust_scales: list[float]
    delta_at_edge: bool
    scale_settled: bool


@dataclass(frozen=True)
class CoreOptions:
    """The estimator options :func:`fit_core` uses (see
    :class:`~smcdesign.identification.static.StaticFrictionFit`)."""

    asymmetric: bool
    robust: bool
    huber_threshold: float
    delta: float
    fit_delta: bool
    stribeck: str
    vs_guess: float | None
    grid_points: int
    grid_decades: float
    min_peak_speeds: int

    def grid(self, a: FloatArray, delta: float) -> FloatArray:
        """Log grid of vs, starting no lower than the speeds ``a`` support it
        (:func:`~smcdesign.identification._static_side.support_floor`)."""
        floor = support_floor(a, delta, self.min_peak_speeds)
        if self.vs_guess is not None:
            c = math.log10(self.vs_guess)
            lo, hi = 10.0 ** (c - self.grid_decades), 10.0 ** (c + self.grid_decades)
        else:
            lo, hi = float(np.min(a)) / 3.0, float(np.max(a))
        lo = max(lo, floor)
        if hi <= lo * 1.0001:
            hi = lo * 10.0
        return np.geomspace(lo, hi, self.grid_points)


class _Core:
    """The side problems of one fit, their profiles and final solves."""

    def __init__(self, opts: CoreOptions, v: FloatArray, f: FloatArray, solver: str,
                 support: list[FloatArray] | None):
        self.opts = opts
        self.solver = solver
        masks = [v > 0, v < 0] if opts.asymmetric else [np.ones(v.size, bool)]
        self.problems = []
        for m in masks:
            a = np.abs(v[m])
            y = np.sign(v[m]) * f[m]
            scale = float(np.max(np.abs(y))) or 1.0
            self.problems.append((m, a, y, scale))
        self.grids_from = [p[1] for p in self.problems] if support is None else support
        self.cache: dict[tuple[int, str, float], _SideProblem] = {}
        self.delta_edge = False

    def side_problem(self, k: int, loss: str, rs: float) -> _SideProblem:
        key = (k, loss, rs)
        if key not in self.cache:
            _m, a, y, scale = self.problems[k]
            self.cache[key] = _SideProblem(
                a, y, loss=loss, huber_m=self.opts.huber_threshold, solver=self.solver,
                scale=scale, robust_scale=rs, stribeck=self.opts.stribeck,
            )
        return self.cache[key]

    def side_fits(self, delta: float, loss: str, rscales: list[float],
                  around: list[float] | None = None) -> list[_SideFit]:
        return [
            _profile_side(self.side_problem(k, loss, rs), delta,
                          self.opts.grid(self.grids_from[k], delta),
                          None if around is None else around[k])
            for k, rs in enumerate(rscales)
        ]

    def best_delta(self, loss: str, rscales: list[float],
                   around: list[float] | None = None) -> tuple[float, list[_SideFit]]:
        """δ and the per-side profile optima (numpy solver); ``around``: per side the vs
        of the previous stage (the search starts in a bracket around it)."""
        if not self.opts.fit_delta:
            return self.opts.delta, self.side_fits(self.opts.delta, loss, rscales, around)
        grid = np.array(_DELTA_GRID)

        def total(d: float) -> float:
            return sum(s.objective for s in self.side_fits(d, loss, rscales, around))

        vals = [total(float(d)) for d in grid]
        k = int(np.argmin(vals))
        self.delta_edge = k in (0, grid.size - 1)
        lo, hi = grid[max(k - 1, 0)], grid[min(k + 1, grid.size - 1)]
        res = minimize_scalar(total, bounds=(lo, hi), method="bounded",
                              options={"xatol": 1e-3})
        d = float(res.x) if res.fun <= vals[k] else float(grid[k])
        return d, self.side_fits(d, loss, rscales, around)

    def final(self, loss: str, rscales: list[float], delta: float,
              fits: list[_SideFit]) -> list[_SideFit]:
        """cvxpy solves at the selected vs (and δ): the reported estimate."""
        return [
            _final_side(self.side_problem(k, loss, rs), delta, sf)
            for k, (rs, sf) in enumerate(zip(rscales, fits, strict=True))
        ]

    # -- the two fits ---------------------------------------------------------------------
    def least_squares(self) -> _CoreFit:
        ones = [1.0] * len(self.problems)
        delta, fits = self.best_delta("ls", ones)
        fits = self.final("ls", ones, delta, fits)
        return self._result(fits, delta, [p[3] for p in self.problems], True)

    def robust(self) -> tuple[_CoreFit, list[float]]:
        """The robust fit and the Huber scale of each side of its final solves (units of
        the side's largest |force|)."""
        rscales = [1.0] * len(self.problems)
        delta, robust_fits = self.best_delta("l1", rscales)
        robust_fits = self.final("l1", rscales, delta, robust_fits)
        huber_scales = rscales
        settled = False
        for it in range(_SCALE_ITERATIONS):
            new = []
            for (_m, a, y, scale), sf in zip(self.problems, robust_fits, strict=True):
                model, _ = _side_jacobian(a, sf.fc, sf.fs, sf.vs, sf.sigma2, delta)
                new.append(_residual_scale(a, y, (y - model) / scale))
            settled = it > 0 and all(
                abs(a_ - b_) <= 0.05 * b_ for a_, b_ in zip(new, rscales, strict=True)
            )
            rscales = new
            if settled:
                break
            huber_scales = rscales
            # the previous stage searched the whole grid under a robust loss: this one
            # starts in a bracket around its vs (and widens to the grid if needed)
            delta, robust_fits = self.best_delta("huber", huber_scales,
                                                 [sf.vs for sf in robust_fits])
        fits = self.final("huber", huber_scales, delta, robust_fits)
        robust_scales = [rs * p[3] for rs, p in zip(rscales, self.problems, strict=True)]
        return self._result(fits, delta, robust_scales, settled), huber_scales

    def _result(self, fits: list[_SideFit], delta: float, robust_scales: list[float],
                settled: bool) -> _CoreFit:
        fp, fn = fits[0], fits[-1]
        neg: dict[str, float | None] = {
            "fc_neg": None, "fs_neg": None, "vs_neg": None, "sigma2_neg": None
        }
        if self.opts.asymmetric:
            neg = {"fc_neg": fn.fc, "fs_neg": fn.fs, "vs_neg": fn.vs, "sigma2_neg": fn.sigma2}
        params = StaticFrictionParams(
            fc=fp.fc, fs=max(fp.fs, 1e-300), vs=fp.vs, sigma2=fp.sigma2, delta=delta, **neg
        )
        sides = [(m, sf) for (m, *_), sf in zip(self.problems, fits, strict=True)]
        return _CoreFit(params, sides, delta, robust_scales, self.delta_edge, settled)


def fit_core(opts: CoreOptions, v: FloatArray, f: FloatArray, solver: str,
             support: list[FloatArray] | None = None) -> _CoreFit:
    """Point estimate of the map (see :class:`_CoreFit` and the module docstring).

    ``support``: per side the speeds that set the floor of the vs grid (default: the
    data's own; a bootstrap passes those of the full data, so that its resamples search
    the same vs range).
    """
    core = _Core(opts, v, f, solver, support)
    return core.robust()[0] if opts.robust else core.least_squares()
