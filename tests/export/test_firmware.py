"""Firmware C export (smcdesign.export.firmware, ``smcdesign codegen``): compiled with gcc in
both precisions and run against the Python controller."""

from __future__ import annotations

import dataclasses
import json
import re
import shutil
import subprocess

import numpy as np
import pytest

from smcdesign import __version__, cli
from smcdesign.controllers import SlidingModeController
from smcdesign.design import GAIN_COLUMNS, GainRow, GainTable, design_point, load_study
from smcdesign.errors import DataError, ModelError
from smcdesign.export import _common
from smcdesign.export.ccode import compile_c, find_c_compiler
from smcdesign.export.firmware import (
    LIBM_FUNCTIONS,
    generate_firmware,
    harness_step_lines,
    split_position,
)
from smcdesign.export.tables import interpolate_gains, write_gain_table
from smcdesign.friction import Dahl, DahlParams, LuGreParams
from smcdesign.sim import ClosedLoop
from smcdesign.sim.references import Sine

needs_cc = pytest.mark.skipif(find_c_compiler() is None, reason="no C compiler")

#: The required flags, plus: no FMA contraction (IEEE operations as written, as in Python),
#: no implicit float -> double promotion (the float build does no double arithmetic) and
#: no implicit narrowing conversions.
STRICT = ("-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-pedantic", "-ffp-contract=off",
          "-Wdouble-promotion", "-Wconversion", "-Wshadow")
FLOAT32 = (*STRICT, "-DSMCDESIGN_FLOAT32")
N_RUN = 2500  # samples of the recorded closed-loop run (0.5 s at 5 kHz)
LSB_16BIT_V = 20.0 / 2**16  # one LSB of a 16-bit DAC over +-10 V: 0.305 mV
OUT_NAMES = ("v", "S", "K", "F_hat", "u_eq", "e", "omega_hat", "u_m")
SIM_NAMES = ("v_cmd", "S", "K", "F_hat", "u_eq", "e", "omega_hat", "u_m")


# ------------------------------------------------------------------------------------------
# fixtures: the design point, a recorded run, the generated and compiled controller
# ------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def study():
    return load_study()


@pytest.fixture(scope="module")
def point(study):
    return design_point(study, payload_kg=study.analysis.payload_kg)


@pytest.fixture(scope="module")
def recorded(study, point):
    """ClosedLoop on the design point's true plant with the study's instruments (noise,
    quantization, delay), reference Sine(1 µm, 2 Hz)."""
    ref = Sine(1e-6, 2.0)
    res = ClosedLoop(point.plant_true, point.controller(), study.instruments).run(
        n_steps=N_RUN, reference=ref)
    t = res.t[:-1]
    r, rd, rdd = ref.evaluate(t)
    q = study.instruments.quantization
    y = res.signals["y"]
    yc, frac = split_position(y, q)
    assert np.all(frac == 0.0)  # the interferometer gives whole counts
    return {"res": res, "r": r, "rd": rd, "rdd": rdd, "y": y, "yc": yc, "q": q}


@pytest.fixture(scope="module")
def built(tmp_path_factory, study, point):
    if find_c_compiler() is None:
        pytest.skip("no C compiler")
    d = tmp_path_factory.mktemp("fw")
    code = generate_firmware(point.controller(), d / "gen", resolution_m=study.instruments
                             .quantization, parameter_hash=study.parameter_hash(),
                             study=study.name)
    exe_d = compile_c(code.sources(), d / "h_double", flags=STRICT)
    exe_f = compile_c(code.sources(), d / "h_float", flags=FLOAT32)
    return {"code": code, "double": exe_d, "float": exe_f, "dir": d}


def _harness(exe, lines) -> np.ndarray:
    out = subprocess.run([str(exe)], input="\n".join(lines) + "\n", capture_output=True,
                         text=True, check=True).stdout
    return np.array([[float(x) for x in ln.split()] for ln in out.splitlines()])


def _run_lines(rec, offset_counts: int = 0, n: int | None = None) -> list[str]:
    n = N_RUN if n is None else n
    q = rec["q"]
    return [f"r {offset_counts}"] + harness_step_lines(  # the run starts at rest at 0
        rec["yc"][:n] + offset_counts, rec["r"][:n] + offset_counts * q, rec["rd"][:n],
        rec["rdd"][:n], q)


def _python_run(ctrl_of_k, rec, n: int) -> np.ndarray:
    """The Python controller stepped over the recorded y and reference; ``ctrl_of_k(k)`` is
    the controller used at sample k (the state vector is carried over)."""
    xc = ctrl_of_k(0).initial_state(0.0)
    rows = []
    for k in range(n):
        xc, v, lg = ctrl_of_k(k).step(xc, rec["y"][k], [rec["r"][k], rec["rd"][k],
                                                        rec["rdd"][k]])
        rows.append([v, *lg])
    return np.array(rows)


def _rel(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Max |a - b| per column relative to the column's range of b."""
    return np.max(np.abs(a - b), axis=0) / np.maximum(np.max(np.abs(b), axis=0), 1e-300)


# ------------------------------------------------------------------------------------------
# (a) double build == the Python controller
# ------------------------------------------------------------------------------------------
@needs_cc
def test_double_build_matches_python_over_a_closed_loop_run(built, recorded, point):
    ctrl = point.controller()
    assert ctrl.params.gain == "variable" and ctrl.params.kalman is not None
    assert ctrl.params.phi > 0 and ctrl.log_names == OUT_NAMES[1:]
    out = _harness(built["double"], _run_lines(recorded))
    assert out.shape == (N_RUN, len(OUT_NAMES))
    sim = np.column_stack([recorded["res"].signals[k] for k in SIM_NAMES])
    # Why 1e-12 and not 0: the C keeps positions relative to the latest measurement
    # (integer count differences, the Kalman state re-based every step), the Python step
    # absolute ones. Both round at the ulp of what they hold (2e-22 m at 1 µm for Python),
    # and the Kalman gain (2e6 (rad/s)/m on the velocity) amplifies that rounding of the
    # ~1e-10 m innovation to ~1e-13 of each signal's range (measured 4e-13; every other
    # operation is the same IEEE operation in the same order, -ffp-contract=off).
    err = _rel(out, sim)
    assert np.all(err <= 1e-12), dict(zip(OUT_NAMES, err, strict=True))
    assert np.max(np.abs(out[:, 0] - sim[:, 0])) <= 1e-12 * np.max(np.abs(sim[:, 0]))


# ------------------------------------------------------------------------------------------
# (b) float32 == double within one LSB of a 16-bit DAC, at 0 and at 50 mm
# ------------------------------------------------------------------------------------------
@needs_cc
def test_float32_build_matches_double_at_0_and_50_mm(built, recorded):
    q = recorded["q"]
    off = int(round(0.05 / q))  # 50 mm in whole counts (40 322 581 counts of 1.24 nm)
    assert abs(off * q - 0.05) < q
    res = {}
    for prec in ("double", "float"):
        for o in (0, off):
            res[prec, o] = _harness(built[prec], _run_lines(recorded, o))
    v_peak = np.max(np.abs(res["double", 0][:, 0]))
    diff = {o: float(np.max(np.abs(res["float", o][:, 0] - res["double", o][:, 0])))
            for o in (0, off)}
    print(f"\nfloat32 vs double, command: {diff[0]:.3g} V at 0 mm, {diff[off]:.3g} V at "
          f"50 mm (peak {v_peak:.3g} V; one 16-bit LSB {LSB_16BIT_V:.3g} V)")
    assert diff[0] < LSB_16BIT_V and diff[off] < LSB_16BIT_V
    # the positions are relative: at 50 mm the double build differs from 0 mm only by the
    # rounding of r + 0.05 m on the host (ulp 7e-18 m)
    assert np.max(np.abs(res["double", off][:, 0] - res["double", 0][:, 0])) < 1e-9
    # and the float build is as good at 50 mm as at 0 (the CasADi export was off by 0.22 V)
    assert diff[off] < 10 * diff[0] + 1e-9


# ------------------------------------------------------------------------------------------
# (c) a gain changed at run time
# ------------------------------------------------------------------------------------------
@needs_cc
def test_gain_changed_at_run_time_matches_python_with_that_gain(built, recorded, point):
    n, k0, k1 = 1600, 600, 1100
    p0 = point.params
    p1 = dataclasses.replace(p0, lam=1.3 * p0.lam, eta=2.5 * p0.eta)
    p2 = dataclasses.replace(p1, phi=0.5 * p0.phi)
    c0, c1, c2 = (SlidingModeController(p) for p in (p0, p1, p2))
    lines = _run_lines(recorded, n=n)
    # after the reset line, step line k is lines[k + 1]
    cmds = (lines[:k0 + 1] + [f"p lambda {p1.lam!r}", f"p eta {p1.eta!r}"]
            + lines[k0 + 1:k1 + 1] + [f"k {p2.lam!r} {p2.phi!r} {p2.eta!r} {p2.K!r}"]
            + lines[k1 + 1:])
    out = _harness(built["double"], cmds)
    py = _python_run(lambda k: c0 if k < k0 else (c1 if k < k1 else c2), recorded, n)
    err = _rel(out, py)
    assert np.all(err <= 1e-12), dict(zip(OUT_NAMES, err, strict=True))
    # the change is effective: the unchanged controller differs
    same = _harness(built["double"], lines)
    assert np.max(np.abs(same[k0 + 5:, 0] - out[k0 + 5:, 0])) > 1e-4


# ------------------------------------------------------------------------------------------
# the other members of the family: first difference, fixed gain, literal pairing, ...
# ------------------------------------------------------------------------------------------
VARIANTS = {
    "fd-fixed-sign-delay0": dict(kalman=None, gain="fixed", K=0.3, phi=0.0, delay=0),
    "fd-causal-kmax": dict(kalman=None, K_max=0.2),
    "kalman-literal-asym-delta1": dict(pairing="literal", friction=LuGreParams(
        sigma0=25.0, sigma1=0.03, sigma2=0.004, fc=0.025, fs=0.033, vs=0.02, delta=1.0,
        fc_neg=0.02, fs_neg=0.028, vs_neg=0.015, sigma2_neg=0.003)),
    "kalman-fixed-no-friction": dict(gain="fixed", K=0.2, friction=None),
}


@needs_cc
@pytest.mark.parametrize("variant", list(VARIANTS))
def test_family_members_match_python(variant, tmp_path, recorded, point):
    params = dataclasses.replace(point.params, **VARIANTS[variant])
    ctrl = SlidingModeController(params)
    code = generate_firmware(ctrl, tmp_path / "g", name="ctl", resolution_m=recorded["q"])
    exe = compile_c(code.sources(), tmp_path / "h", flags=STRICT)
    n = 500
    out = _harness(exe, _run_lines(recorded, n=n))
    py = _python_run(lambda k: ctrl, recorded, n)
    err = _rel(out, py)
    assert np.all(err <= 1e-12), dict(zip(OUT_NAMES, err, strict=True))
    if params.phi > 0:  # (with sgn(S) a float rounding may flip the sign where S ~ 0)
        exe_f = compile_c(code.sources(), tmp_path / "hf", flags=FLOAT32)
        off = int(round(0.05 / recorded["q"]))
        out_f = _harness(exe_f, _run_lines(recorded, off, n=n))
        assert np.max(np.abs(out_f[:, 0] - out[:, 0])) < LSB_16BIT_V


def test_refuses_what_it_cannot_export(tmp_path, point):
    dahl = dataclasses.replace(point.params, friction=Dahl(DahlParams(sigma0=25.0, fc=0.025)))
    with pytest.raises(ModelError, match="LuGre friction observer only.*Dahl"):
        generate_firmware(dahl, tmp_path / "a", resolution_m=1e-9)
    frac = dataclasses.replace(point.params, friction=LuGreParams(
        sigma0=25.0, sigma1=0.03, sigma2=0.004, fc=0.025, fs=0.033, vs=0.02, delta=1.5))
    with pytest.raises(ModelError, match="Stribeck exponent delta=1.5"):
        generate_firmware(frac, tmp_path / "b", resolution_m=1e-9)
    from smcdesign.controllers import PIDController, PIDParams

    pid = PIDController(PIDParams(kp=1.0, ki=0.0, kd=0.0, lead=7.958e-4))
    with pytest.raises(ModelError, match="sliding mode controllers"):
        generate_firmware(pid, tmp_path / "c", resolution_m=1e-9)
    with pytest.raises(ValueError, match="resolution_m"):
        generate_firmware(point.controller(), tmp_path / "d", resolution_m=0.0)
    assert not any(tmp_path.iterdir())


# ------------------------------------------------------------------------------------------
# (d) no malloc, no globals, libm only exp/fabs;  (e) T, units and the hash in the header
# ------------------------------------------------------------------------------------------
_C_KEYWORDS = {"if", "for", "while", "return", "sizeof", "switch", "else", "do"}


def _strip_comments(text: str) -> str:
    text = re.sub(r"/\*.*?\*/", " ", text, flags=re.S)
    text = re.sub(r"//[^\n]*", " ", text)
    return re.sub(r'"(?:\\.|[^"\\])*"', '""', text)


@needs_cc
def test_source_has_no_malloc_no_globals_and_only_the_listed_libm_calls(built):
    code = built["code"]
    nm = code.name
    text = _strip_comments(code.source.read_text() + code.header.read_text())
    assert not re.search(r"\b(malloc|calloc|realloc|free|alloca)\b", text)
    # file-scope objects: only the one static const struct of designed values
    top = "\n".join(ln for ln in text.splitlines() if not ln.lstrip().startswith("#"))
    while re.search(r"\{[^{}]*\}", top):
        top = re.sub(r"\{[^{}]*\}", "@", top)  # innermost braces first
    top = re.sub(r"\)\s*@", ");", top).replace("@", "")  # a function body ends a statement
    decls = [" ".join(d.split()) for d in top.split(";") if d.strip()]
    objects = [d for d in decls if not d.startswith("typedef") and "(" not in d]
    assert objects == [f"static const {nm}_params_t {nm}_design ="], objects
    assert len([d for d in decls if "(" in d]) >= 12  # prototypes and definitions
    # every call is to the controller's own functions, a macro of the .c or an allowed libm
    calls = set(re.findall(r"\b([A-Za-z_]\w*)\s*\(", text)) - _C_KEYWORDS
    own = {c for c in calls if c.startswith((f"{nm}_", f"{nm.upper()}_")) or c.endswith("_")}
    macros = {"EXP_", "FABS_", "R_"}
    libm = calls - own - macros - {f"{nm}_real_t", "int64_t"}
    allowed = {f for pair in LIBM_FUNCTIONS for f in pair}
    assert libm <= allowed, libm
    assert libm == allowed  # the header's list is exact: both precisions' functions occur
    hdr = code.header.read_text()
    assert "libm functions called: exp, fabs (float build: expf, fabsf)" in hdr
    # the objects: no data or bss symbol (no globals, no static variables), external
    # references only to the allowed libm functions (and what the compiler may call for a
    # struct copy)
    nm_tool = shutil.which("nm")
    if nm_tool is None:
        pytest.skip("no nm")
    for flags, tag in ((STRICT, "d"), (FLOAT32, "f")):
        obj = compile_c([code.source], built["dir"] / f"ctl_{tag}.o", flags=flags,
                        compile_only=True)
        syms = subprocess.run([nm_tool, str(obj)], capture_output=True, text=True,
                              check=True).stdout.split("\n")
        kinds = {ln.split()[-2]: ln.split()[-1] for ln in syms if len(ln.split()) >= 2}
        assert not {k for k in kinds if k in "BbDdCGgSs"}, syms
        undefined = {ln.split()[-1] for ln in syms if ln.split()[:1] == ["U"]}
        assert undefined <= allowed | {"memcpy", "memset"}, undefined
        want = {"exp", "fabs"} if tag == "d" else {"expf", "fabsf"}
        assert undefined & allowed <= want


@needs_cc
def test_header_carries_sample_time_units_and_parameter_hash(built, study, point):
    code = built["code"]
    hdr = code.header.read_text()
    nm = code.name.upper()
    assert f"#define {nm}_SAMPLE_TIME_S 0.0002 /* [s] */" in hdr
    assert "Sample time T = 0.0002 s (5000 Hz)" in hdr
    assert f'#define {nm}_PARAMETER_SHA256 "{study.parameter_hash()}"' in hdr
    assert f'#define {nm}_VERSION "smcdesign {__version__}"' in hdr
    assert "#include <stdint.h>" in hdr and "int32_t y_counts; /* [counts]" in hdr
    for unit in ("[1/s", "[V", "[rad/s", "[kg m^2", "[N m/V", "[m/rad", "[s", "[m/count",
                 "[m/s]", "[m/s^2]", "[counts]"):
        assert unit in hdr, unit
    # every params field has a unit comment
    body = hdr.split("typedef struct {", 1)[1].split(f"}} {code.name}_params_t;")[0]
    decls = [ln for ln in body.splitlines() if ln.strip()]
    assert decls and all(re.search(r"/\* \[[^\]]+\] ", ln) for ln in decls)
    for field in ("lambda", "eta", "K", "K_max", "phi", "j_hat", "k_u", "lead", "u_max", "T",
                  "resolution", "sigma0", "fs_neg", "kf_A", "kf_L", "kf_shift", "gain_law"):
        assert re.search(rf"\b{field}(\[|;)", body), field
    meta = json.loads(code.metadata.read_text())
    assert meta["parameter_sha256"] == study.parameter_hash()
    assert meta["sample_time_s"] == point.params.T
    assert meta["params"]["lambda"]["value"] == point.params.lam
    # the macros compile and have the values
    src = built["dir"] / "macros.c"
    src.write_text(f'#include <stdio.h>\n#include "{code.header.name}"\nint main(void)\n{{\n'
                   f'    printf("%.17g %s\\n", {nm}_SAMPLE_TIME_S, {nm}_PARAMETER_SHA256);\n'
                   "    return 0;\n}\n")
    exe = compile_c([src], built["dir"] / "macros", flags=(*STRICT, f"-I{code.directory}"))
    t, h = subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout.split()
    assert float(t) == point.params.T and h == study.parameter_hash()


# ------------------------------------------------------------------------------------------
# gain scheduling from the gain-table header
# ------------------------------------------------------------------------------------------
def _table(study, point) -> GainTable:
    pay, amp, frq = (0.0, 5.0), (1e-6, 5e-6), (2.0,)
    lam, eta, phi, K = point.params.lam, point.params.eta, point.params.phi, point.K_fixed
    rows = []
    for i, p in enumerate(pay):
        for j, a in enumerate(amp):
            for f in frq:
                vals = dict.fromkeys(GAIN_COLUMNS, 1.0)
                vals.update(payload_kg=p, amplitude_m=a, frequency_hz=f,
                            lambda_per_s=lam * (1.0 - 0.2 * i), eta_V=eta * (1 + j + 2 * i),
                            phi_rad_per_s=phi * (1.0 + 0.5 * j), K_fixed_V=K * (1 + i / 3))
                rows.append(GainRow(**vals))
    meta = {"version": __version__, "study": study.name, "sample_time_s": study.T,
            "parameter_sha256": study.parameter_hash(), "gain_law": "variable",
            "pairing": "causal"}
    return GainTable(rows=tuple(rows), payload_kg=pay, amplitude_m=amp, frequency_hz=frq,
                     metadata=meta)


@needs_cc
def test_gain_schedule_from_the_table_header_drives_the_step(tmp_path, study, point,
                                                            recorded):
    table = _table(study, point)
    code = generate_firmware(point.controller(), tmp_path / "s", name="sched",
                             resolution_m=recorded["q"], parameter_hash=study.parameter_hash(),
                             gain_table=table)
    assert code.schedule and (code.directory / "sched_gains.h").is_file()
    assert "sched_gains_interp(payload_kg, amplitude_m, frequency_hz)" in (
        code.directory / "sched_schedule.h").read_text()
    exe = compile_c(code.sources(), tmp_path / "h", flags=STRICT)
    probes = [(0.0, 1e-6, 2.0), (5.0, 5e-6, 2.0), (2.5, 1e-6, 2.0), (1.0, 4e-6, 7.0),
              (-3.0, 9e-6, 0.0), (3.7, 2.2e-6, 2.0)]
    got = _harness(exe, [x for pr in probes for x in (f"g {pr[0]!r} {pr[1]!r} {pr[2]!r}",
                                                      "P")])
    for pr, row in zip(probes, got, strict=True):
        g = interpolate_gains(table, *pr)
        want = [g["lambda_per_s"], g["phi_rad_per_s"], g["eta_V"], g["K_fixed_V"]]
        assert row.tolist() == want  # C and Python twins: the same operations, bit for bit
    # at the grid points the tabulated values exactly; between them linear
    g = interpolate_gains(table, 2.5, 1e-6, 2.0)
    assert g["lambda_per_s"] == pytest.approx(0.9 * point.params.lam, rel=1e-15)
    assert interpolate_gains(table, 5.0, 5e-6, 2.0)["eta_V"] == table.rows[3].eta_V
    # the scheduled gains drive the step exactly as the Python controller with them
    n, pr = 400, (3.7, 2.2e-6, 2.0)
    g = interpolate_gains(table, *pr)
    lines = _run_lines(recorded, n=n)
    out = _harness(exe, [f"g {pr[0]!r} {pr[1]!r} {pr[2]!r}", *lines])
    ctrl = SlidingModeController(dataclasses.replace(
        point.params, lam=g["lambda_per_s"], phi=g["phi_rad_per_s"], eta=g["eta_V"],
        K=g["K_fixed_V"]))
    err = _rel(out, _python_run(lambda k: ctrl, recorded, n))
    assert np.all(err <= 1e-12), dict(zip(OUT_NAMES, err, strict=True))
    # float build of the schedule compiles too
    compile_c(code.sources(), tmp_path / "hf", flags=FLOAT32)
    # a table of other parameters is refused
    other = dataclasses.replace(table, metadata={**table.metadata,
                                                 "parameter_sha256": "0" * 64})
    with pytest.raises(DataError, match="recompute"):
        generate_firmware(point.controller(), tmp_path / "x", resolution_m=1e-9,
                          parameter_hash=study.parameter_hash(), gain_table=other)


# ------------------------------------------------------------------------------------------
# (f) the set is written atomically
# ------------------------------------------------------------------------------------------
def test_multi_file_write_is_atomic(tmp_path, monkeypatch, study, point):
    out = tmp_path / "fw"
    table = _table(study, point)
    kw = dict(resolution_m=1.24e-9, parameter_hash=study.parameter_hash(), gain_table=table)
    code = generate_firmware(point.controller(), out, **kw)
    (out / "notes.txt").write_text("mine\n")  # not part of the set: carried over
    old = {p.name: p.read_bytes() for p in out.iterdir()}
    assert len(code.files()) == 6 and set(old) == {p.name for p in code.files()} | {
        "notes.txt"}
    # the new set differs (another λ); its 4th file fails
    new_ctrl = SlidingModeController(dataclasses.replace(point.params, lam=99.0))
    real = _common._write_member
    calls = []

    def failing(path, data):
        calls.append(path.name)
        if len(calls) == 4:
            raise OSError(28, "No space left on device", str(path))
        real(path, data)

    monkeypatch.setattr(_common, "_write_member", failing)
    with pytest.raises(OSError, match="No space left"):
        generate_firmware(new_ctrl, out, **kw)
    assert len(calls) == 4
    assert {p.name: p.read_bytes() for p in out.iterdir()} == old  # the old set, intact
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fw"]  # no temporary left
    # without the failure the new set replaces the old one as a whole
    monkeypatch.setattr(_common, "_write_member", real)
    generate_firmware(new_ctrl, out, **kw)
    now = {p.name: p.read_bytes() for p in out.iterdir()}
    assert set(now) == set(old) and now["notes.txt"] == b"mine\n"
    assert b"99.0" in now["vgsmc.c"] and now["vgsmc.c"] != old["vgsmc.c"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fw"]
    # the fallback without renameat2 (two renames) gives the same result
    monkeypatch.setattr(_common, "_exchange", lambda a, b: False)
    generate_firmware(point.controller(), out, **kw)
    assert {p.name: p.read_bytes() for p in out.iterdir()} == old
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fw"]
    # a directory with subdirectories is not replaced
    (out / "build").mkdir()
    with pytest.raises(ValueError, match="subdirectories"):
        generate_firmware(point.controller(), out, **kw)
    assert (out / "build").is_dir()


# ------------------------------------------------------------------------------------------
# the command
# ------------------------------------------------------------------------------------------
@pytest.fixture()
def main(monkeypatch):
    monkeypatch.setattr(cli, "COMMAND_MODULES", ("smcdesign.cli.design",))
    return cli.main


@needs_cc
def test_codegen_command_writes_a_compilable_set(main, tmp_path, study, point, capsys):
    out = tmp_path / "code"
    assert main(["codegen", "--out", str(out)]) == 0
    names = sorted(p.name for p in out.iterdir())
    assert names == ["vgsmc.c", "vgsmc.h", "vgsmc.json", "vgsmc_main.c"]
    assert capsys.readouterr().out.startswith(f"wrote {out}: vgsmc.h, vgsmc.c")
    for flags in (STRICT, FLOAT32):
        compile_c([out / "vgsmc.c", out / "vgsmc_main.c"], tmp_path / "h", flags=flags)
    meta = json.loads((out / "vgsmc.json").read_text())
    assert meta["resolution_m_per_count"] == study.instruments.quantization
    assert meta["design_point"]["payload_kg"] == 0.0
    # with a gain table of this study: the schedule
    tab = tmp_path / "T.json"
    write_gain_table(_table(study, point), tab)
    out2 = tmp_path / "code2"
    assert main(["codegen", "--out", str(out2), "--name", "axis_x", "--no-main",
                 "--gain-table", str(tab), "--resolution", "1e-9", "--quiet"]) == 0
    assert sorted(p.name for p in out2.iterdir()) == [
        "axis_x.c", "axis_x.h", "axis_x.json", "axis_x_gains.h", "axis_x_schedule.h"]
    use = tmp_path / "use.c"
    use.write_text('#include "axis_x_schedule.h"\nint main(void)\n{\n'
                   "    axis_x_params_t p;\n    axis_x_state_t s;\n"
                   "    axis_x_default_params(&p);\n    axis_x_schedule(&p, 2.5, 1e-6, 2.0);\n"
                   "    return axis_x_init(&s, &p);\n}\n")
    compile_c([out2 / "axis_x.c", use], tmp_path / "u", flags=(*STRICT, f"-I{out2}"))
    # bad inputs: one line on stderr, exit 2, nothing written
    bad = tmp_path / "bad.json"
    bad.write_text("{}")
    for args in (["--gain-table", str(bad)], ["--name", "9x"], ["--resolution", "-1"]):
        target = tmp_path / "none"
        capsys.readouterr()
        assert main(["codegen", "--out", str(target), *args]) == 2
        assert len(capsys.readouterr().err.strip().splitlines()) == 1
        assert not target.exists()
