"""Robust stability certificate of the linearised loop (common Lyapunov LMI, cvxpy).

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
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from smcdesign.analysis.loops import DiscreteLoop, discrete_loop
from smcdesign.controllers.smc import SMCParams
from smcdesign.design.bounds import _range
from smcdesign.errors import SolverError
from smcdesign.friction import as_friction_model
from smcdesign.plants import PlantModel, two_mass_model

__all__ = [
    "RobustCertificate",
    "robust_certificate",
]

FloatArray = NDArray[np.float64]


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
        from smcdesign._core.io import json_safe as fin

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
        raise SolverError("no SDP solver available: install clarabel or scs")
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
    plant: Any,
    friction: Any,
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
    plant : PlantModel or BallScrewParams
        The true plant whose rigid inertia (changed where its family says,
        :meth:`PlantModel.with_rigid_inertia`; for the ball screw J_rot) and friction
        stiffness vary; the other parameters stay. ``BallScrewParams`` means the two-mass
        ball screw with those parameters.
    friction : FrictionModel, parameters of one, or None
        The friction model whose small-motion stiffness varies (``None``: the plant's).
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

    Raises
    ------
    SolverError
        No SDP solver (clarabel, scs) is installed. A solver that fails on the problem
        does not raise: the certificate is returned infeasible, naming the status.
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

    base_plant = plant if isinstance(plant, PlantModel) else two_mass_model(plant, friction)
    fm = base_plant.friction if friction is None else as_friction_model(friction)
    if fm is None:
        raise ValueError("robust_certificate: the plant has no friction model to vary")

    def build(J: float, s0: float) -> DiscreteLoop:
        pl = base_plant.with_rigid_inertia(J).with_friction(fm.with_stiffness(s0))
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
