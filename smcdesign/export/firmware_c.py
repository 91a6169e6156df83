"""The C text of the firmware controller (:mod:`smcdesign.export.firmware`): the params
fields, the header, the source of ``<name>_init``/``_reset``/``_step``, the harness and the
gain-schedule header, rendered from a controller's design values."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from smcdesign import __version__
from smcdesign.controllers.frontends import KalmanFrontEnd
from smcdesign.controllers.smc import SlidingModeController, SMCParams
from smcdesign.errors import ModelError
from smcdesign.export._common import _ident, c_double
from smcdesign.friction.lugre import LuGre

__all__ = ["LIBM_FUNCTIONS", "MAX_STRIBECK_EXPONENT", "schedule_header"]

FloatArray = NDArray[np.float64]


#: The libm functions the generated controller calls (double build, float build).
LIBM_FUNCTIONS = (("exp", "expf"), ("fabs", "fabsf"))
#: Largest integer Stribeck exponent δ the C evaluates by repeated multiplication.
MAX_STRIBECK_EXPONENT = 8

_LOGS = (  # outputs besides v: (field, unit, meaning); order of SlidingModeController.log_names
    ("S", "N m s (drive units)", "sliding variable S = J_hat (e_dot + 2 lambda e + lambda^2 "
     "int e)"),
    ("K", "V", "switching gain"),
    ("F_hat", "V", "friction estimate F_hat / K_u"),
    ("u_eq", "V", "equivalent control u_eq / K_u"),
    ("e", "m", "tracking error of the slide, (theta_d - theta_hat) * lead"),
    ("omega_hat", "rad/s (m/s direct drive)", "drive velocity estimate"),
    ("u_m", "V", "model torque u_m / K_u (J_hat * acceleration + friction estimate)"),
)


@dataclass(frozen=True)
class _Field:
    ctype: str  # "real", "u8" or "real[n]" / "real[n][n]"
    name: str
    unit: str
    doc: str
    value: Any
    check: str = ""  # C condition that must hold (on ``p->name``), "" = none


# ------------------------------------------------------------------------------------------
# what the controller asks for
# ------------------------------------------------------------------------------------------
def _stribeck_exponent(model: LuGre) -> int:
    delta = float(model.params.delta)
    n = int(round(delta))
    if n != delta or not 1 <= n <= MAX_STRIBECK_EXPONENT:
        raise ModelError(
            f"firmware export: the Stribeck exponent delta={delta!r} of the nominal LuGre "
            f"friction must be an integer in 1..{MAX_STRIBECK_EXPONENT} (the C evaluates "
            "|v/vs|^delta by multiplication; pow is not in its libm set exp, fabs)"
        )
    return n


def _kalman_shift(fe: KalmanFrontEnd) -> FloatArray:
    """State change of the filter per metre of measured position (a rigid translation), after
    checking that the model is invariant under it (A d = d, C d = 1)."""
    kf = fe.estimator
    d = fe.filter_rest_state(1.0)
    A, C = np.asarray(kf.A, float), np.asarray(kf.C, float)
    if C.shape[0] != 1 or np.asarray(kf.L).shape != (kf.nx, 1) or \
            np.asarray(kf.B).shape != (kf.nx, 1):
        raise ModelError("firmware export: the Kalman filter must have one input and one "
                         f"measured output, got C {C.shape}, B {np.shape(kf.B)}, "
                         f"L {np.shape(kf.L)}")
    scale = float(np.max(np.abs(A))) * float(np.max(np.abs(d))) + 1.0
    res_a = float(np.max(np.abs(A @ d - d)))
    res_c = abs(float((C @ d)[0]) - 1.0)
    if res_a > 1e-9 * scale or res_c > 1e-12:
        raise ModelError(
            "firmware export: the Kalman model is not invariant under a translation of the "
            f"positions (|A d - d| = {res_a:.3g}, |C d - 1| = {res_c:.3g} for the rest "
            "direction d), so its state cannot be kept relative to the measurement; the "
            "export re-bases positions every step for the float32 build"
        )
    return d


def _fields(params: SMCParams, resolution_m: float, shift: FloatArray | None) -> list[_Field]:
    p = params
    fr = p.friction
    obs = fr is not None
    if obs and not isinstance(fr, LuGre):
        raise ModelError(
            f"firmware export supports the LuGre friction observer only; the controller's "
            f"nominal friction is {type(fr).__name__} ({getattr(fr, 'kind', '?')}). Fit a "
            "LuGre model to it (smcdesign identify) or export with friction=None"
        )
    lp = fr.params if isinstance(fr, LuGre) else None
    drive = "drive units: N m, rad for a screw; N, m for a direct drive"
    f: list[_Field] = [
        _Field("real", "lambda", "1/s", "surface weight lambda: double pole of the error "
               "dynamics at -lambda", p.lam, "> 0"),
        _Field("real", "eta", "V", "reaching margin eta of the variable gain K = |u - u_m| + "
               "eta", p.eta, ">= 0"),
        _Field("real", "K", "V", "fixed switching gain (gain_law FIXED)", p.K, ">= 0"),
        _Field("real", "K_max", "V", "clamp of the variable gain; 0 = unbounded",
               0.0 if p.K_max is None else p.K_max, ">= 0"),
        _Field("real", "phi", "rad/s", "boundary layer: sat(S / (J_hat phi)); 0 = sign(S)",
               p.phi, ">= 0"),
        _Field("real", "j_hat", "kg m^2", "nominal inertia at the drive J_hat", p.j_hat, "> 0"),
        _Field("real", "k_u", "N m/V", "nominal amplifier torque gain K_u_hat", p.k_u, "> 0"),
        _Field("real", "lead", "m/rad", "lead of the screw l_p (slide m per drive rad; 1 for "
               "a direct drive)", p.lead, "> 0"),
        _Field("real", "u_max", "V", "DAC limit: the command is clipped to +-u_max", p.u_max,
               "> 0"),
        _Field("real", "T", "s", "sample period (the Kalman matrices and the observer are "
               "designed for it)", p.T, "> 0"),
        _Field("real", "resolution", "m/count", "measured slide position per count of "
               "inputs.y_counts and inputs.r_counts", resolution_m, "> 0"),
        _Field("real", "sigma0", "N m/rad", f"LuGre bristle stiffness ({drive})",
               lp.sigma0 if lp else 0.0, "> 0"),
        _Field("real", "sigma1", "N m s/rad", "LuGre bristle damping", lp.sigma1 if lp else 0.0,
               ">= 0"),
        _Field("real", "sigma2", "N m s/rad", "LuGre viscous coefficient, v >= 0",
               lp.sigma2 if lp else 0.0, ">= 0"),
        _Field("real", "fc", "N m", "LuGre Coulomb level, v >= 0", lp.fc if lp else 0.0, ">= 0"),
        _Field("real", "fs", "N m", "LuGre static level, v >= 0 (>= fc)",
               lp.fs if lp else 0.0, "> 0"),
        _Field("real", "vs", "rad/s", "LuGre Stribeck velocity, v >= 0", lp.vs if lp else 0.0,
               "> 0"),
        _Field("real", "sigma2_neg", "N m s/rad", "LuGre viscous coefficient, v < 0",
               lp.sigma2_negative if lp else 0.0, ">= 0"),
        _Field("real", "fc_neg", "N m", "LuGre Coulomb level (magnitude), v < 0",
               lp.fc_negative if lp else 0.0, ">= 0"),
        _Field("real", "fs_neg", "N m", "LuGre static level (magnitude), v < 0 (>= fc_neg)",
               lp.fs_negative if lp else 0.0, "> 0"),
        _Field("real", "vs_neg", "rad/s", "LuGre Stribeck velocity, v < 0",
               lp.vs_negative if lp else 0.0, "> 0"),
    ]
    if shift is not None and p.kalman is not None:
        kf = p.kalman
        n = kf.nx
        f += [
            _Field(f"real[{n}][{n}]", "kf_A", "-", "Kalman model: x- = A x + B (u - F_hat)",
                   np.asarray(kf.A, float).tolist()),
            _Field(f"real[{n}]", "kf_B", "state per N m", "Kalman input vector B",
                   np.asarray(kf.B, float)[:, 0].tolist()),
            _Field(f"real[{n}]", "kf_C", "m per state", "Kalman output row C (measured slide "
                   "position)", np.asarray(kf.C, float)[0].tolist()),
            _Field(f"real[{n}]", "kf_L", "state per m", "Kalman (filter) gain: x = x- + L (y "
                   "- C x-)", np.asarray(kf.L, float)[:, 0].tolist()),
            _Field(f"real[{n}]", "kf_shift", "state per m", "state of a rigid translation by "
                   "1 m of measured position (re-basing of the positions)", shift.tolist()),
        ]
    f += [
        _Field("u8", "gain_law", "-", "switching gain: 0 = FIXED (K), 1 = VARIABLE (eqs. "
               "12-16)", 0 if p.gain == "fixed" else 1, "<= 1"),
        _Field("u8", "pairing", "-", "sample pairing of the variable gain: 0 = CAUSAL, 1 = "
               "LITERAL (eq. 15 as printed)", 0 if p.pairing == "causal" else 1, "<= 1"),
        _Field("u8", "delay", "samples", "computation delay of the loop (0 or 1)", p.delay,
               "<= 1"),
        _Field("u8", "friction_observer", "-", "1 = LuGre friction observer, 0 = F_hat = 0",
               1 if obs else 0, "<= 1"),
        _Field("u8", "stribeck_exponent", "-", f"LuGre Stribeck exponent delta, 1..."
               f"{MAX_STRIBECK_EXPONENT}", _stribeck_exponent(fr) if isinstance(fr, LuGre)
               else 2, ""),
    ]
    return f


# ------------------------------------------------------------------------------------------
# C text
# ------------------------------------------------------------------------------------------
def _decl(fd: _Field, nm: str) -> str:
    if fd.ctype == "real":
        return f"{nm}_real_t {fd.name};"
    if fd.ctype == "u8":
        return f"uint8_t {fd.name};"
    dims = "".join(f"[{nm.upper()}_NX]" for _ in range(fd.ctype.count("[")))
    return f"{nm}_real_t {fd.name}{dims};"


def _init_value(fd: _Field, R: str) -> str:
    if fd.ctype == "u8":
        return f"{int(fd.value)}u"
    if fd.ctype == "real":
        return f"{R}({c_double(float(fd.value))})"
    v = fd.value
    if isinstance(v[0], list):
        rows = ",\n        ".join("{" + ", ".join(f"{R}({c_double(x)})" for x in row) + "}"
                                  for row in v)
        return "{\n        " + rows + "}"
    return "{" + ", ".join(f"{R}({c_double(x)})" for x in v) + "}"


def _comment_wrap(text: str, indent: str = " * ", width: int = 92) -> str:
    words, lines, cur = text.split(), [], ""
    for w in words:
        if cur and len(indent) + len(cur) + 1 + len(w) > width:
            lines.append(cur)
            cur = w
        else:
            cur = f"{cur} {w}" if cur else w
    if cur:
        lines.append(cur)
    return "\n".join(indent + ln for ln in lines)


def _header(nm: str, fields: Sequence[_Field], *, ctrl: SlidingModeController,
            n_kf: int, kf_pos: int, kf_vel: int, parameter_hash: str, study: str,
            resolution_m: float) -> str:
    N = nm.upper()
    p = ctrl.params
    law = ("fixed-gain SMC (eq. 8)" if p.gain == "fixed" else
           f"variable-gain SMC (eqs. 12-16, {p.pairing} pairing)")
    est = "steady-state Kalman filter" if n_kf else "first difference"
    obs = "LuGre friction observer (exact exponential update)" if p.friction is not None \
        else "no friction feedforward"
    libm_d = ", ".join(d for d, _ in LIBM_FUNCTIONS)
    libm_f = ", ".join(f for _, f in LIBM_FUNCTIONS)
    h = [
        f"/* {nm}.h: firmware sliding mode controller '{ctrl.name}'.",
        " *",
        _comment_wrap(f"{law}; {est} of the drive position and velocity; {obs}."),
        f" * Generated by smcdesign {__version__} from study '{study}'.",
        " * Design parameter hash (sha256 of the plant and friction parameters):",
        f" *   {parameter_hash}",
        f" * Sample time T = {c_double(p.T)} s ({1.0 / p.T:.6g} Hz): call {nm}_step once per "
        "sample.",
        f" * Position resolution: {c_double(resolution_m)} m per count.",
        " *",
        " * Units: SI. Measured slide position and reference in counts of params.resolution",
        " * [m] (+ a remainder in m for the reference), reference velocity m/s, acceleration",
        " * m/s^2, command V. Internally: drive angle rad, torque N m (for a direct drive,",
        " * lead = 1: m and N). Every field below states its unit.",
        " *",
        " * Precision: double by default; compile with -DSMCDESIGN_FLOAT32 for a float build",
        f" * ({nm}_real_t = float, float literals and libm functions, no double arithmetic).",
        " * Positions are never absolute in floating point: the measured position is an",
        " * integer count, and each step re-bases the origin on the latest measurement (count",
        " * differences in int64, the Kalman state relative to the measurement), so the float",
        " * build is as accurate at a 50 mm stroke as at 0.",
        " *",
        f" * libm functions called: {libm_d} (float build: {libm_f}). No malloc/free, no",
        " * global or static variables: the caller owns the state and the parameters (the",
        " * designed values are one static const struct in the .c file).",
        " *",
        " * Use:",
        f" *   {nm}_params_t p;  {nm}_state_t s;  {nm}_inputs_t in;  {nm}_outputs_t out;",
        f" *   {nm}_default_params(&p);               the designed values (tunable fields)",
        f" *   if ({nm}_init(&s, &p) != {N}_OK) ...      checks p; at rest at count 0",
        f" *   {nm}_reset(&s, &p, encoder_counts());   at rest at the measured position",
        " *   every T seconds:",
        " *     in.y_counts = encoder_counts();  in.r_counts, in.r_frac, in.r_dot, in.r_ddot",
        f" *     {nm}_step(&s, &p, &in, &out);      then write out.v [V] to the DAC",
        f" * Gains may be changed between steps (p.lambda, p.eta, ... or {nm}_set_gains).",
        " */",
        f"#ifndef {N}_H",
        f"#define {N}_H",
        "",
        "#include <stdint.h>",
        "",
        "#ifdef SMCDESIGN_FLOAT32",
        f"typedef float {nm}_real_t;",
        "#else",
        f"typedef double {nm}_real_t;",
        "#endif",
        "",
        f"#define {N}_VERSION \"smcdesign {__version__}\"",
        f"#define {N}_PARAMETER_SHA256 \"{parameter_hash}\"",
        f"#define {N}_SAMPLE_TIME_S {c_double(p.T)} /* [s] */",
        f"#define {N}_RESOLUTION_M {c_double(resolution_m)} /* [m/count] (design value) */",
        f"#define {N}_LIBM \"{libm_d}\"",
        f"#define {N}_OK 0",
        f"#define {N}_EPARAM (-1) /* a parameter is out of its range */",
        f"#define {N}_GAIN_FIXED 0u",
        f"#define {N}_GAIN_VARIABLE 1u",
        f"#define {N}_PAIRING_CAUSAL 0u",
        f"#define {N}_PAIRING_LITERAL 1u",
    ]
    if n_kf:
        h += [
            f"#define {N}_NX {n_kf} /* Kalman filter states */",
            f"#define {N}_KF_POSITION {kf_pos} /* index of the drive position [rad] */",
            f"#define {N}_KF_VELOCITY {kf_vel} /* index of the drive velocity [rad/s] */",
        ]
    h += ["", "/** Tunable parameters (designed values: " + nm + "_default_params). */",
          "typedef struct {"]
    for fd in fields:
        decl = _decl(fd, nm)
        cond = f", {fd.check}" if fd.check else ""
        h.append(f"    {decl} /* [{fd.unit}{cond}] {fd.doc} */")
    h += [f"}} {nm}_params_t;", "",
          "/** Controller state (owned by the caller; set by init/reset). */",
          "typedef struct {",
          "    int32_t y_prev; /* [counts] measured position of the previous sample: the origin"
          " */",
          f"    {nm}_real_t omega_prev; /* [rad/s] drive velocity estimate at k-1 */",
          f"    {nm}_real_t e_int; /* [rad s] integral of the drive error */",
          f"    {nm}_real_t z_hat; /* [rad] LuGre bristle state of the observer */",
          f"    {nm}_real_t u1, u2, u3; /* [N m] commanded torque at k-1, k-2, k-3 */",
          f"    {nm}_real_t um_prev; /* [N m] model torque u_m at k-1 (literal pairing) */",
          f"    {nm}_real_t f_prev; /* [N m] friction estimate at k-1 */"]
    if n_kf:
        h.append(f"    {nm}_real_t x_pred[{N}_NX]; /* Kalman prediction for this sample, "
                 "positions relative to y_prev */")
    h += [f"}} {nm}_state_t;", "",
          "/** Inputs of one sample. */",
          "typedef struct {",
          "    int32_t y_counts; /* [counts] measured slide position y = y_counts * resolution"
          " */",
          "    int32_t r_counts; /* [counts] reference position, whole counts */",
          f"    {nm}_real_t r_frac; /* [m] reference beyond r_counts: r = r_counts * "
          "resolution + r_frac (keep |r_frac| within a few counts) */",
          f"    {nm}_real_t r_dot; /* [m/s] reference velocity */",
          f"    {nm}_real_t r_ddot; /* [m/s^2] reference acceleration */",
          f"}} {nm}_inputs_t;", "",
          "/** Outputs of one sample. */",
          "typedef struct {",
          f"    {nm}_real_t v; /* [V] command to the DAC, within +-u_max */"]
    for fld, unit, doc in _LOGS:
        h.append(f"    {nm}_real_t {fld}; /* [{unit}] {doc} */")
    h += [f"}} {nm}_outputs_t;", "",
          "/** The designed values of every parameter. */",
          f"void {nm}_default_params({nm}_params_t *p);",
          f"/** {N}_OK, or {N}_EPARAM when a parameter is outside the range its comment"
          " states. */",
          f"int {nm}_check_params(const {nm}_params_t *p);",
          f"/** Check p and set the state at rest at count 0: {N}_OK or {N}_EPARAM. */",
          f"int {nm}_init({nm}_state_t *s, const {nm}_params_t *p);",
          "/** State at rest with the slide at the measured position y0_counts [counts]. */",
          f"void {nm}_reset({nm}_state_t *s, const {nm}_params_t *p, int32_t y0_counts);",
          "/** Set lambda [1/s], phi [rad/s], eta [V] and the fixed K [V] (a gain schedule). */",
          f"void {nm}_set_gains({nm}_params_t *p, {nm}_real_t lambda, {nm}_real_t phi,",
          f"{' ' * (len(nm) + 15)}{nm}_real_t eta, {nm}_real_t K);",
          "/** One sample: the command and the logs for the inputs; advances the state. */",
          f"void {nm}_step({nm}_state_t *s, const {nm}_params_t *p, const {nm}_inputs_t *in,",
          f"{' ' * (len(nm) + 10)}{nm}_outputs_t *out);",
          "", f"#endif /* {N}_H */", ""]
    return "\n".join(h)


def _source(nm: str, fields: Sequence[_Field], *, n_kf: int, kf_pos: int, kf_vel: int,
            ctrl: SlidingModeController) -> str:
    N = nm.upper()
    rt = f"{nm}_real_t"
    init = ",\n".join(f"    .{fd.name} = {_init_value(fd, 'R_')}" for fd in fields)
    checks = []
    for fd in fields:
        if not fd.check:
            continue
        if fd.ctype == "u8":
            checks.append(f"p->{fd.name} {fd.check}u")
        elif fd.name in ("sigma0", "sigma1", "sigma2", "fc", "fs", "vs", "sigma2_neg",
                         "fc_neg", "fs_neg", "vs_neg"):
            continue
        else:
            op, val = fd.check.split()
            checks.append(f"p->{fd.name} {op} R_({val})")
    ok = "\n        && ".join(f"({c})" for c in checks)
    fric = []
    for fd in fields:
        if fd.name in ("sigma0", "sigma1", "sigma2", "fc", "fs", "vs", "sigma2_neg", "fc_neg",
                       "fs_neg", "vs_neg"):
            op, val = fd.check.split()
            fric.append(f"p->{fd.name} {op} R_({val})")
    fric += ["p->fs >= p->fc", "p->fs_neg >= p->fc_neg", "p->stribeck_exponent >= 1u",
             f"p->stribeck_exponent <= {MAX_STRIBECK_EXPONENT}u"]
    fric_ok = "\n            && ".join(f"({c})" for c in fric)
    s: list[str] = [
        f"/* {nm}.c: firmware sliding mode controller '{ctrl.name}' (see {nm}.h).",
        f" * Generated by smcdesign {__version__}. C99; no malloc, no global or static"
        " variables",
        " * (the designed values are one static const struct).",
        " */",
        f"#include \"{nm}.h\"",
        "",
        "#include <math.h>",
        "",
        "#ifdef SMCDESIGN_FLOAT32",
        "#define EXP_(x) expf(x)",
        "#define FABS_(x) fabsf(x)",
        "#else",
        "#define EXP_(x) exp(x)",
        "#define FABS_(x) fabs(x)",
        "#endif",
        f"#define R_(x) (({rt})(x))",
        "",
        "/* the designed values */",
        f"static const {nm}_params_t {nm}_design = {{",
        init,
        "};",
        "",
        f"void {nm}_default_params({nm}_params_t *p)",
        "{",
        f"    *p = {nm}_design;",
        "}",
        "",
        f"int {nm}_check_params(const {nm}_params_t *p)",
        "{",
    ]
    s += [
        f"    if (!({ok})) {{",
        f"        return {N}_EPARAM;",
        "    }",
        f"    if (p->friction_observer == 1u && !({fric_ok})) {{",
        f"        return {N}_EPARAM;",
        "    }",
        f"    return {N}_OK;",
        "}",
        "",
        f"void {nm}_reset({nm}_state_t *s, const {nm}_params_t *p, int32_t y0_counts)",
        "{",
    ]
    if n_kf:
        s.append("    int i;")
    s += [
        "    (void)p;",
        "    s->y_prev = y0_counts;",
        "    s->omega_prev = R_(0);",
        "    s->e_int = R_(0);",
        "    s->z_hat = R_(0);",
        "    s->u1 = R_(0);",
        "    s->u2 = R_(0);",
        "    s->u3 = R_(0);",
        "    s->um_prev = R_(0);",
        "    s->f_prev = R_(0);",
    ]
    if n_kf:
        s.append(f"    for (i = 0; i < {N}_NX; ++i) s->x_pred[i] = R_(0); "
                 "/* at rest at the origin */")
    s += [
        "}",
        "",
        f"int {nm}_init({nm}_state_t *s, const {nm}_params_t *p)",
        "{",
        f"    const int rc = {nm}_check_params(p);",
        f"    {nm}_reset(s, p, 0);",
        "    return rc;",
        "}",
        "",
        f"void {nm}_set_gains({nm}_params_t *p, {rt} lambda, {rt} phi, {rt} eta, {rt} K)",
        "{",
        "    p->lambda = lambda;",
        "    p->phi = phi;",
        "    p->eta = eta;",
        "    p->K = K;",
        "}",
        "",
        "/* Stribeck curve g(v) = fc + (fs - fc) exp(-|v/vs|^delta), delta an integer. */",
        f"static {rt} stribeck_(const {nm}_params_t *p, {rt} v, {rt} fc, {rt} fs, {rt} vs)",
        "{",
        f"    const {rt} x = v / vs;",
        f"    {rt} expo;",
        "    if (p->stribeck_exponent == 2u) {",
        "        expo = x * x;",
        "    } else {",
        f"        const {rt} ax = FABS_(x);",
        "        uint8_t i;",
        "        expo = ax;",
        "        for (i = 1u; i < p->stribeck_exponent; ++i) expo = expo * ax;",
        "    }",
        "    return fc + (fs - fc) * EXP_(-expo);",
        "}",
        "",
        f"void {nm}_step({nm}_state_t *s, const {nm}_params_t *p, const {nm}_inputs_t *in,",
        f"{' ' * (len(nm) + 10)}{nm}_outputs_t *out)",
        "{",
        f"    const {rt} T = p->T;",
        f"    const {rt} lead = p->lead;",
        f"    const {rt} j_hat = p->j_hat;",
        f"    const {rt} k_u = p->k_u;",
        f"    const {rt} lam = p->lambda;",
        f"    const {rt} hist[3] = {{s->u1, s->u2, s->u3}};",
        "    const unsigned d = p->delay == 0u ? 0u : 1u; /* in range even unchecked */",
        "    /* re-basing: positions below are relative to the measurement y[k]; the",
        "     * increments are integer differences of counts (exact, int64) */",
        f"    const {rt} dy = ({rt})((int64_t)in->y_counts - (int64_t)s->y_prev)"
        " * p->resolution;",
        f"    const {rt} r_rel = ({rt})((int64_t)in->r_counts - (int64_t)in->y_counts)"
        " * p->resolution\n        + in->r_frac;",
        f"    {rt} th, w, acc, e, e_dot, a_d, e_int, S, z_n, f_hat, u_eq, K, u_m, sw, u, v, "
        "u_sat, u_next;",
    ]
    if n_kf:
        s += [
            f"    {rt} xh[{N}_NX], innov = R_(0);",
            "    int i, j;",
            "    /* Kalman correction: the prediction moved to the new origin by the measured",
            "     * increment (a rigid translation of the model), then y - C x- = -C x- */",
            f"    for (i = 0; i < {N}_NX; ++i) xh[i] = s->x_pred[i] - dy * p->kf_shift[i];",
            f"    for (i = 0; i < {N}_NX; ++i) innov = innov - p->kf_C[i] * xh[i];",
            f"    for (i = 0; i < {N}_NX; ++i) xh[i] = xh[i] + p->kf_L[i] * innov;",
            f"    th = xh[{N}_KF_POSITION];",
            f"    w = xh[{N}_KF_VELOCITY];",
        ]
    else:
        s += [
            "    /* first difference of the drive position */",
            "    th = R_(0);",
            "    w = (dy / lead) / T;",
        ]
    s += [
        "    acc = (w - s->omega_prev) / T;",
        "    e = r_rel / lead - th;",
        "    e_dot = in->r_dot / lead - w;",
        "    a_d = in->r_ddot / lead;",
        "    e_int = s->e_int + T * e;",
        "    S = j_hat * (e_dot + R_(2.0) * lam * e + lam * lam * e_int);",
        "    /* LuGre observer: exact solution of dz/dt = w - a z, a = sigma0 |w| / g(w), w"
        " held */",
        "    if (p->friction_observer == 1u) {",
        "        const int pos = w >= R_(0);",
        f"        const {rt} g = pos ? stribeck_(p, w, p->fc, p->fs, p->vs)",
        "                           : stribeck_(p, w, p->fc_neg, p->fs_neg, p->vs_neg);",
        f"        const {rt} s2 = pos ? p->sigma2 : p->sigma2_neg;",
        f"        const {rt} a = p->sigma0 * FABS_(w) / g;",
        f"        const {rt} decay = EXP_(-a * T);",
        f"        const {rt} sgn = w > R_(0) ? R_(1) : (w < R_(0) ? R_(-1) : R_(0));",
        f"        {rt} dz;",
        "        z_n = s->z_hat * decay + sgn * (g / p->sigma0) * (R_(1) - decay);",
        "        dz = w - a * z_n;",
        "        f_hat = p->sigma0 * z_n + p->sigma1 * dz + s2 * w;",
        "    } else {",
        "        z_n = s->z_hat;",
        "        f_hat = R_(0);",
        "    }",
        "    u_eq = j_hat * a_d + f_hat + j_hat * (R_(2.0) * lam * e_dot + lam * lam * e);",
        "    /* switching gain */",
        f"    if (p->gain_law == {N}_GAIN_FIXED) {{",
        "        K = p->K * k_u;",
        "        u_m = j_hat * acc + f_hat;",
        f"    }} else if (p->pairing == {N}_PAIRING_LITERAL) {{",
        "        u_m = j_hat * acc + f_hat;",
        "        K = FABS_(s->u1 - s->um_prev) + p->eta * k_u;",
        "    } else {",
    ]
    if n_kf:
        s += [
            "        /* the filter predicted the latest velocity increment with the torque",
            "         * applied over [k-1, k), net of the F_hat subtracted then */",
            f"        const {rt} u_bar = hist[d];",
            f"        const {rt} f_bar = s->f_prev;",
        ]
    else:
        s += [
            "        /* the second difference averages the torques of [k-2, k) */",
            f"        const {rt} u_bar = R_(0.5) * (hist[d] + hist[d + 1u]);",
            f"        const {rt} f_bar = R_(0.5) * (f_hat + s->f_prev);",
        ]
    s += [
        "        u_m = j_hat * acc + f_bar;",
        "        K = FABS_(u_bar - u_m) + p->eta * k_u;",
        "    }",
        f"    if (p->gain_law != {N}_GAIN_FIXED && p->K_max > R_(0)) {{",
        f"        const {rt} k_max = p->K_max * k_u;",
        "        if (K > k_max) K = k_max;",
        "    }",
        "    if (p->phi > R_(0)) {",
        "        sw = S / (j_hat * p->phi);",
        "        if (sw > R_(1)) sw = R_(1);",
        "        if (sw < R_(-1)) sw = R_(-1);",
        "    } else {",
        "        sw = S > R_(0) ? R_(1) : (S < R_(0) ? R_(-1) : R_(0));",
        "    }",
        "    u = u_eq + K * sw;",
        "    v = u / k_u;",
        "    if (v > p->u_max) v = p->u_max;",
        "    if (v < -p->u_max) v = -p->u_max;",
        "    u_sat = v * k_u;",
        "    u_next = d == 0u ? u_sat : s->u1; /* torque applied over [k, k+1) */",
    ]
    if n_kf:
        s += [
            "    /* Kalman prediction for k+1, relative to the origin y[k] */",
            f"    for (i = 0; i < {N}_NX; ++i) {{",
            f"        {rt} acc_i = R_(0);",
            f"        for (j = 0; j < {N}_NX; ++j) acc_i = acc_i + p->kf_A[i][j] * xh[j];",
            "        s->x_pred[i] = acc_i + p->kf_B[i] * (u_next - f_hat);",
            "    }",
        ]
    else:
        s.append("    (void)u_next;")
    s += [
        "    s->y_prev = in->y_counts;",
        "    s->omega_prev = w;",
        "    s->e_int = e_int;",
        "    s->z_hat = z_n;",
        "    s->u3 = s->u2;",
        "    s->u2 = s->u1;",
        "    s->u1 = u_sat;",
        "    s->um_prev = u_m;",
        "    s->f_prev = f_hat;",
        "    out->v = v;",
        "    out->S = S;",
        "    out->K = K / k_u;",
        "    out->F_hat = f_hat / k_u;",
        "    out->u_eq = u_eq / k_u;",
        "    out->e = e * lead;",
        "    out->omega_hat = w;",
        "    out->u_m = u_m / k_u;",
        "}",
        "",
    ]
    del kf_pos, kf_vel
    return "\n".join(s)


def _harness_source(nm: str, fields: Sequence[_Field], *, schedule: bool = False) -> str:
    """C source of the stdin/stdout harness ``<name>_main.c`` of a firmware controller.

    Commands on stdin (whitespace separated), one per line:

    * ``s y_counts r_counts r_frac r_dot r_ddot`` — one step; prints ``v`` and the logs
      (``S K F_hat u_eq e omega_hat u_m``) with ``%.17g``;
    * ``r y0_counts`` — reset at rest at ``y0_counts``;
    * ``p NAME VALUE`` — set a scalar parameter (then checks the parameters);
    * ``k lambda phi eta K`` — ``<name>_set_gains``;
    * ``g payload_kg amplitude_m frequency_hz`` — the gain schedule (with a gain table);
    * ``P`` — prints ``lambda phi eta K``.

    Exit status 0 at the end of input, 2 on a malformed command, 3 on invalid parameters.
    """
    rt = f"{nm}_real_t"
    setters = []
    for fd in fields:
        if fd.ctype == "real":
            setters.append(f"if (strcmp(name, \"{fd.name}\") == 0) p->{fd.name} = "
                           f"({rt})value;")
        elif fd.ctype == "u8":
            setters.append(f"if (strcmp(name, \"{fd.name}\") == 0) p->{fd.name} = "
                           "(uint8_t)value;")
    set_body = "\n    else ".join(setters)
    sched_inc = f"#include \"{nm}_schedule.h\"\n" if schedule else ""
    sched_cmd = (
        "        } else if (strcmp(cmd, \"g\") == 0) {\n"
        "            double pl, am, fq;\n"
        "            if (scanf(\"%lf %lf %lf\", &pl, &am, &fq) != 3) return 2;\n"
        f"            {nm}_schedule(&p, pl, am, fq);\n"
        f"            if ({nm}_check_params(&p) != 0) return 3;\n"
    ) if schedule else ""
    return f"""/* {nm}_main.c: test harness of the firmware controller {nm} (host only).
 *
 * Generated by smcdesign {__version__}. Commands on stdin, one per line:
 *   s y_counts r_counts r_frac r_dot r_ddot   one step; prints v S K F_hat u_eq e omega_hat u_m
 *   r y0_counts                              reset at rest at y0_counts
 *   p NAME VALUE                             set a scalar parameter
 *   k lambda phi eta K                       {nm}_set_gains{" " * max(0, 25 - len(nm))}
 *   g payload_kg amplitude_m frequency_hz    gain schedule (when generated with a table)
 *   P                                        print lambda phi eta K
 * Numbers are printed with %.17g. Exit status 2: malformed input; 3: invalid parameters.
 * Build: cc -std=c99 -O2 -Wall -Wextra -Werror -pedantic {nm}.c {nm}_main.c -lm
 *        (add -DSMCDESIGN_FLOAT32 for the float build)
 */
#include <stdio.h>
#include <string.h>
#include "{nm}.h"
{sched_inc}
static int set_param({nm}_params_t *p, const char *name, double value)
{{
    {set_body}
    else return 1;
    return 0;
}}

int main(void)
{{
    {nm}_params_t p;
    {nm}_state_t s;
    {nm}_inputs_t in;
    {nm}_outputs_t out;
    char cmd[16];
    {nm}_default_params(&p);
    if ({nm}_init(&s, &p) != {nm.upper()}_OK) return 3;
    while (scanf("%15s", cmd) == 1) {{
        if (strcmp(cmd, "s") == 0) {{
            long yc, rc;
            double rf, rd, rdd;
            if (scanf("%ld %ld %lf %lf %lf", &yc, &rc, &rf, &rd, &rdd) != 5) return 2;
            in.y_counts = (int32_t)yc;
            in.r_counts = (int32_t)rc;
            in.r_frac = ({rt})rf;
            in.r_dot = ({rt})rd;
            in.r_ddot = ({rt})rdd;
            {nm}_step(&s, &p, &in, &out);
            printf("%.17g %.17g %.17g %.17g %.17g %.17g %.17g %.17g\\n", (double)out.v,
                   (double)out.S, (double)out.K, (double)out.F_hat, (double)out.u_eq,
                   (double)out.e, (double)out.omega_hat, (double)out.u_m);
        }} else if (strcmp(cmd, "r") == 0) {{
            long y0;
            if (scanf("%ld", &y0) != 1) return 2;
            {nm}_reset(&s, &p, (int32_t)y0);
        }} else if (strcmp(cmd, "p") == 0) {{
            char name[32];
            double value;
            if (scanf("%31s %lf", name, &value) != 2) return 2;
            if (set_param(&p, name, value) != 0) return 2;
            if ({nm}_check_params(&p) != 0) return 3;
        }} else if (strcmp(cmd, "k") == 0) {{
            double la, ph, et, kk;
            if (scanf("%lf %lf %lf %lf", &la, &ph, &et, &kk) != 4) return 2;
            {nm}_set_gains(&p, ({rt})la, ({rt})ph, ({rt})et, ({rt})kk);
            if ({nm}_check_params(&p) != 0) return 3;
{sched_cmd}        }} else if (strcmp(cmd, "P") == 0) {{
            printf("%.17g %.17g %.17g %.17g\\n", (double)p.lambda, (double)p.phi,
                   (double)p.eta, (double)p.K);
        }} else {{
            return 2;
        }}
    }}
    return 0;
}}
"""


def schedule_header(name: str, gains_prefix: str) -> str:
    """``<name>_schedule.h``: ``<name>_schedule(params, payload_kg, amplitude_m,
    frequency_hz)`` fills λ, φ, η and the fixed K of ``params`` from the gain table header
    ``<gains_prefix>.h`` by multilinear interpolation (``<gains_prefix>_interp``)."""
    nm, gp = _ident(name), _ident(gains_prefix)
    N = nm.upper()
    rt = f"{nm}_real_t"
    return f"""/* {nm}_schedule.h: gain schedule of the firmware controller {nm}.
 *
 * Generated by smcdesign {__version__}. {nm}_schedule fills params->lambda [1/s],
 * params->phi [rad/s], params->eta [V] and params->K [V] (the fixed-gain equivalent) with
 * the design at an operating condition, interpolated (multilinear, clamped to the grid)
 * in the gain table {gp}.h (smcdesign gains). Call it between steps, e.g. when the
 * payload changes; the other parameters are left as they are.
 */
#ifndef {N}_SCHEDULE_H
#define {N}_SCHEDULE_H

#include "{nm}.h"
#include "{gp}.h"

static inline void {nm}_schedule({nm}_params_t *p, double payload_kg, double amplitude_m,
                                double frequency_hz)
{{
    const {gp}_t g = {gp}_interp(payload_kg, amplitude_m, frequency_hz);
    {nm}_set_gains(p, ({rt})g.lambda_per_s, ({rt})g.phi_rad_per_s, ({rt})g.eta_V,
                  ({rt})g.K_fixed_V);
}}

#endif /* {N}_SCHEDULE_H */
"""


# ------------------------------------------------------------------------------------------
# public entry points
# ------------------------------------------------------------------------------------------
