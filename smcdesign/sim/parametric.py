"""Plant dynamics with the parameters as graph inputs: one compiled loop per structure.

A :class:`~smcdesign.plants.base.PlantModel` bakes its numbers into ``f(x, u)``; every
Monte Carlo draw (inertia, payload, friction fields) would then need its own graph and its
own C compilation. :func:`loop_plant` rewrites the plant as ``f(x, [u; p])`` with a numeric
parameter vector ``p`` that the draw changes and a *structure* that it does not:

* the mechanical part is linear in every family here, dxm/dt = A xm + b_u u − b_F F, with F
  the friction force on the drive body. A, b_u, b_F (and the measurement row c, position =
  c·xm) are read numerically from the plant's own functions; their nonzero entries are
  inputs, their sparsity pattern is the structure;
* the friction rows come from the model's
  :meth:`~smcdesign.friction.FrictionModel.parametric_rhs` on its
  :meth:`~smcdesign.friction.FrictionModel.parameter_vector` (LuGre: both sides' terms);
* ``p`` also carries the actuator gain and the Stribeck velocities of the refinement rule.

The rewrite is checked, not trusted: ``f(x, [u; p(plant)])`` must equal ``plant.f(x, u)`` at
a set of test states (both directions of motion, presliding and sliding, displaced bodies)
to 1e-12 relative to each row's scale — at eight states the first time a structure is seen
(is the plant of this form at all?), at two for every further plant of it (were its numbers
read right?). A plant that is not of this form (nonlinear
mechanics, a friction model without a parametric form, friction that depends on the drive
position) gets a :class:`LoopPlant` with an empty ``p`` and its own numbers baked in —
correct, one graph per parameter set.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from smcdesign.plants.base import PlantModel

__all__ = ["LoopPlant", "loop_plant", "baked_plant", "oscillatory_rate"]

FloatArray = NDArray[np.float64]

#: Agreement required between the parametric rewrite and the plant's own ``f`` [relative to
#: each row's scale]: both evaluate the same arithmetic up to the order of a few sums, so
#: they agree to a few ulps; 1e-12 leaves room for that and catches any modelling difference.
_VERIFY_RTOL = 1e-12


@dataclass(frozen=True, eq=False)
class LoopPlant:
    """A plant as the engines integrate it: ``f(x, up)`` with ``up = [u; p]``.

    Attributes
    ----------
    key : str
        Structure key: plants with equal keys share ``f`` and ``h`` (same object).
    f : casadi.Function
        ``f(x, up) -> dx/dt``, ``up`` = [actuator output u; p].
    h : casadi.Function
        ``h(x, p) -> [measured position (m), drive velocity, friction]``.
    p : ndarray
        This plant's parameter vector (empty for a baked plant).
    nx, drive_velocity : int
        State size and the drive-velocity index.
    i_gain : int
        Index in ``p`` of the actuator gain (-1: baked, use ``gain``).
    i_vs : int
        Index in ``p`` of the smallest and (next) largest Stribeck velocity (-1: baked).
    gain : float
        Actuator gain [input unit per V] (the value, also when it is in ``p``).
    vs : tuple of float
        Smallest and largest Stribeck velocity (values).
    parametric : bool
        Whether the parameters are inputs.
    """

    key: str
    f: ca.Function
    h: ca.Function
    p: FloatArray
    nx: int
    drive_velocity: int
    i_gain: int
    i_vs: int
    gain: float
    vs: tuple[float, float]
    parametric: bool

    def gain_expr(self, up_or_p: Any, offset: int) -> Any:
        """The actuator gain as an expression of the parameter vector (offset into it)."""
        return up_or_p[offset + self.i_gain] if self.i_gain >= 0 else self.gain

    def vs_expr(self, up: Any, offset: int) -> tuple[Any, Any]:
        """(vs_min, vs_max) as expressions of ``up`` (offset of p in it) or numbers."""
        if self.i_vs < 0:
            return self.vs
        return up[offset + self.i_vs], up[offset + self.i_vs + 1]


#: Per-process graphs by structure key (``f``, ``h``): equal structures share one object.
_STRUCTURES: dict[str, tuple[ca.Function, ca.Function]] = {}
#: Structure keys whose rewrite passed the full check (:func:`_verified` at all test states).
_VERIFIED: set[str] = set()


def _vs(plant: PlantModel) -> tuple[float, float]:
    fm = plant.friction
    if fm is None:
        return (1.0, 1.0)
    return (float(fm.velocity_scale()), float(fm.velocity_scale_max()))


def baked_plant(plant: PlantModel) -> LoopPlant:
    """The plant's own functions, numbers baked in; keyed by their serialized content."""
    xs = ca.SX.sym("x", plant.nx)
    up = ca.SX.sym("up", 1)
    ps = ca.SX.sym("p", 0)
    f = ca.Function("plant_f", [xs, up], [plant.f(xs, up[0])], ["x", "up"], ["dx"])
    h = ca.Function("plant_h", [xs, ps], [plant.h(xs)], ["x", "p"], ["y"])
    blob = "baked|" + f.serialize() + "|" + h.serialize()
    key = hashlib.sha256(blob.encode()).hexdigest()[:24]
    f, h = _STRUCTURES.setdefault(key, (f, h))
    return LoopPlant(key=key, f=f, h=h, p=np.zeros(0), nx=plant.nx,
                     drive_velocity=plant.drive_velocity, i_gain=-1, i_vs=-1,
                     gain=float(plant.actuator_gain), vs=_vs(plant), parametric=False)


#: Plant families (name, states, mechanics type) whose mechanical part was shown linear
#: symbolically: further plants of them read (A, b_u, c) numerically (:func:`_linear_parts`).
_LINEAR_FAMILIES: set[tuple[Any, ...]] = set()


def _family(plant: PlantModel) -> tuple[Any, ...]:
    return (plant.name, plant.states, plant.n_mech, type(plant.mech).__qualname__)


def _linear_parts(plant: PlantModel) -> tuple[FloatArray, FloatArray, FloatArray] | None:
    """(A, b_u, c) of the mechanical part if it is linear (no affine term), else None.

    The first plant of a family is checked symbolically (Jacobians independent of the
    state); for the family's further plants the columns are read numerically, A e_j =
    f(e_j, 0), b_u = f(0, 1), c_j = h(e_j) (exact for a linear map: the other terms are
    products with 0), and :func:`loop_plant` still checks the rewrite against ``plant.f``
    at two states."""
    nm = plant.n_mech
    if _family(plant) in _LINEAR_FAMILIES:
        # one call each, the columns evaluated side by side (CasADi maps over them)
        eye = np.eye(nm)
        a = np.asarray(plant.f_free(eye, np.zeros((1, nm))), dtype=float).reshape(nm, nm)
        b = np.asarray(plant.f_free(np.zeros(nm), 1.0), dtype=float).ravel()
        cols = np.zeros((plant.nx, nm))
        cols[:nm] = eye
        c = np.asarray(plant.h(cols), dtype=float)[0].ravel()
        return a, b, c
    xs = ca.SX.sym("xm", nm)
    us = ca.SX.sym("u")
    fx = plant.f_free(xs, us)
    ja, jb = ca.jacobian(fx, xs), ca.jacobian(fx, us)
    hx = plant.h_free(xs)[0]
    jc = ca.jacobian(hx, xs)
    if any(ca.depends_on(j, ca.vertcat(xs, us)) for j in (ja, jb, jc)):
        return None
    fn = ca.Function("lin", [xs, us], [ja, jb, jc, fx, hx])
    a, b, c, f0, h0 = (np.array(v, dtype=float) for v in fn(np.zeros(nm), 0.0))
    if np.any(f0 != 0.0) or np.any(h0 != 0.0):
        return None
    _LINEAR_FAMILIES.add(_family(plant))
    return a, b.ravel(), c.ravel()


def _test_states(plant: PlantModel) -> list[tuple[FloatArray, float]]:
    """States and inputs at which the rewrite must equal the plant: both directions,
    presliding and sliding speeds, displaced and deflected bodies (seeded, deterministic)."""
    fm = plant.friction
    rng = np.random.default_rng(20261216)
    vmax = 10.0 * _vs(plant)[1]
    zsc = fm.deflection_scale() if fm is not None else np.zeros(0)
    u_top = plant.actuator_gain * plant.u_max
    out = []
    for k in range(8):
        x = rng.normal(0.0, 1.0, plant.nx) * 1e-3
        x[plant.drive_velocity] = (-1) ** k * vmax * rng.uniform(0.0, 2.0) * (k > 0)
        if k % 2:  # a displaced drive (position-dependent friction)
            x[plant.drive_position] = rng.uniform(-10.0, 10.0)
        if fm is not None:
            x[plant.n_mech:] = zsc * rng.uniform(-1.0, 1.0, zsc.size)
        out.append((x, float(u_top * rng.uniform(-1.0, 1.0))))
    return out


def loop_plant(plant: PlantModel) -> LoopPlant:
    """The plant with its parameters as inputs when it has the form of the module docstring
    (verified against ``plant.f``), else with its numbers baked in."""
    fm = plant.friction
    pf = None if fm is None else fm.parameter_vector()
    lin = _linear_parts(plant)
    if lin is None or (fm is not None and pf is None):
        return baked_plant(plant)
    a, b_u, c = lin
    nm, nx, iw = plant.n_mech, plant.nx, plant.drive_velocity
    # b_F from the plant itself: f_mech(x, u) − A xm − b_u u = −b_F F(x), at a deflected rest
    b_f = np.zeros(nm)
    if fm is not None:
        x1 = np.zeros(nx)
        x1[nm:] = fm.deflection_scale()
        fx = np.asarray(plant.f(x1, 0.0)).ravel()[:nm]
        force = float(np.asarray(plant.h(x1)).ravel()[2])
        if force == 0.0:
            return baked_plant(plant)
        b_f = -fx / force
    pat_a = np.flatnonzero(a.ravel() != 0.0)
    pat_b = np.flatnonzero(b_u != 0.0)
    pat_f = np.flatnonzero(b_f != 0.0)
    pat_c = np.flatnonzero(c != 0.0)
    pf = np.zeros(0) if pf is None else np.asarray(pf, dtype=float)
    # p = [gain, vs_min, vs_max, A nz, b_u nz, b_F nz, c nz, friction]
    p = np.concatenate([[plant.actuator_gain], _vs(plant), a.ravel()[pat_a], b_u[pat_b],
                        b_f[pat_f], c[pat_c], pf])
    key_src = repr((nm, nx, iw, plant.drive_position, pat_a.tolist(), pat_b.tolist(),
                    pat_f.tolist(), pat_c.tolist(),
                    None if fm is None else fm.parametric_key(), pf.size, plant.states))
    key = hashlib.sha256(key_src.encode()).hexdigest()[:24]
    hit = _STRUCTURES.get(key)
    if hit is None:
        hit = _build(nm, nx, iw, plant.drive_position, pat_a, pat_b, pat_f, pat_c, fm, pf.size)
    lp = LoopPlant(key=key, f=hit[0], h=hit[1], p=p, nx=nx, drive_velocity=iw, i_gain=0,
                   i_vs=1, gain=float(plant.actuator_gain), vs=_vs(plant), parametric=True)
    # the full check once per structure (is the plant of this form at all?), then two states
    # per plant (were its numbers read right?)
    if not _verified(plant, lp, lin, 8 if key not in _VERIFIED else 2):
        return baked_plant(plant)
    _STRUCTURES.setdefault(key, hit)
    _VERIFIED.add(key)
    return lp


#: Per structure key: the Jacobian ∂f/∂x of the rewritten plant, ``(x, up) -> J``.
_JACOBIANS: dict[str, ca.Function] = {}


def oscillatory_rate(plant: PlantModel, lp: LoopPlant) -> float:
    """:meth:`PlantModel.oscillatory_rate` (largest eigenvalue modulus at rest [1/s]) from
    the Jacobian of ``lp`` (built once per structure, numbers as inputs) when it is
    parametric, else the plant's own (a symbolic Jacobian per plant)."""
    if not lp.parametric:
        return plant.oscillatory_rate()
    jac = _JACOBIANS.get(lp.key)
    if jac is None:
        xs = ca.SX.sym("x", lp.nx)
        ups = ca.SX.sym("up", 1 + lp.p.size)
        jac = _JACOBIANS.setdefault(lp.key, ca.Function("plant_jac", [xs, ups],
                                                        [ca.jacobian(lp.f(xs, ups), xs)]))
    a = np.array(jac(np.zeros(lp.nx), np.concatenate([[0.0], lp.p])), dtype=float)
    return float(np.max(np.abs(np.linalg.eigvals(a))))


def _build(nm: int, nx: int, iw: int, ip: int, pat_a: NDArray[Any], pat_b: NDArray[Any],
           pat_f: NDArray[Any], pat_c: NDArray[Any], fm: Any,
           n_fric: int) -> tuple[ca.Function, ca.Function]:
    n_p = 3 + pat_a.size + pat_b.size + pat_f.size + pat_c.size + n_fric
    x = ca.SX.sym("x", nx)
    up = ca.SX.sym("up", 1 + n_p)
    ps = ca.SX.sym("p", n_p)

    def parts(pv: Any) -> tuple[Any, Any, Any, Any, Any]:
        k = 3
        a_nz = pv[k : k + pat_a.size]
        k += pat_a.size
        b_nz = pv[k : k + pat_b.size]
        k += pat_b.size
        f_nz = pv[k : k + pat_f.size]
        k += pat_f.size
        c_nz = pv[k : k + pat_c.size]
        k += pat_c.size
        return a_nz, b_nz, f_nz, c_nz, pv[k : k + n_fric]

    def dynamics(xx: Any, u: Any, pv: Any) -> tuple[Any, Any, Any]:
        a_nz, b_nz, f_nz, c_nz, fr_p = parts(pv)
        xm = xx[:nm]
        w = xm[iw]
        if fm is None:
            dz, force = ca.SX.zeros(0, 1), ca.SX(0.0)
        else:
            if getattr(fm, "uses_position", False):  # as compose() hands it over
                dz, force = fm.parametric_rhs(xx[nm:], w, fr_p, position=xm[ip])
            else:
                dz, force = fm.parametric_rhs(xx[nm:], w, fr_p)
        rows: list[Any] = [ca.SX(0.0) for _ in range(nm)]
        for j, idx in enumerate(pat_a):
            r, col = divmod(int(idx), nm)
            rows[r] = rows[r] + a_nz[j] * xm[col]
        for j, r in enumerate(pat_b):
            rows[int(r)] = rows[int(r)] + b_nz[j] * u
        for j, r in enumerate(pat_f):
            rows[int(r)] = rows[int(r)] - f_nz[j] * force
        pos: Any = ca.SX(0.0)
        for j, col in enumerate(pat_c):
            pos = pos + c_nz[j] * xm[int(col)]
        return ca.vertcat(*rows, dz), ca.vertcat(pos, w, force), force

    dx, _, _ = dynamics(x, up[0], up[1:])
    f = ca.Function("plant_fp", [x, up], [dx], ["x", "up"], ["dx"])
    _, y, _ = dynamics(x, 0.0, ps)
    h = ca.Function("plant_hp", [x, ps], [y], ["x", "p"], ["y"])
    return f, h


def _verified(plant: PlantModel, lp: LoopPlant,
              lin: tuple[FloatArray, FloatArray, FloatArray], n_states: int) -> bool:
    """The rewrite equals the plant's own f and h at the test states (module docstring),
    each row to :data:`_VERIFY_RTOL` of the sum of its terms' magnitudes."""
    nm, iw = plant.n_mech, plant.drive_velocity
    a = np.abs(lin[0])
    b = np.abs(lin[1])
    for x, u in _test_states(plant)[:n_states]:
        ref = np.asarray(plant.f(x, u)).ravel()
        got = np.asarray(lp.f(x, np.concatenate([[u], lp.p]))).ravel()
        href = np.asarray(plant.h(x)).ravel()
        hgot = np.asarray(lp.h(x, lp.p)).ravel()
        force = abs(href[2])
        w = abs(x[iw])
        scale = np.abs(ref) + 3.0 * w
        scale[:nm] += a @ np.abs(x[:nm]) + b * abs(u) + force * np.max(a, initial=0.0)
        hscale = np.abs(href) + np.array([np.sum(np.abs(x[:nm])), w, 3.0 * force])
        for want, have, sc in ((ref, got, scale), (href, hgot, hscale)):
            if not np.all(np.isfinite(have)) or np.any(np.abs(want - have)
                                                       > _VERIFY_RTOL * sc + 1e-300):
                return False
    return True
