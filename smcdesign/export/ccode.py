"""Export: gain tables (CSV, JSON, C header) and C code of the controller step.

* :func:`write_gain_table` writes a :class:`~smcdesign.design.gaintable.GainTable` by file suffix:
  ``.csv`` (``#`` metadata lines, then one row per operating condition; units in the
  column names), ``.json`` (metadata — package version, sha256 of the plant/friction
  parameters — units, axes and rows) or ``.h`` (C99 header: ``static const`` arrays and a
  documented ``static inline`` nearest-neighbour lookup).
* :func:`generate_controller_c` generates the controller step (xc, y, ref) → (xc_next, v,
  log) with CasADi's ``CodeGenerator`` (self-contained C99, ``with_header``): for the SMC
  this is the variable gain, the sliding surface, the LuGre friction observer and the
  Kalman filter update — the very expression the simulator runs. A small harness
  ``<name>_main.c`` reads an initial state and then ``y r r_dot r_ddot`` lines from stdin
  and prints ``v xc_next... log...`` per line (``%.17g``).
* :func:`compile_c` compiles C sources with the system compiler (``cc``), ``-std=c99 -Wall
  -Werror -pedantic`` by default — the generated code needs no warning exceptions.

All files are written atomically (:mod:`smcdesign._core.io`).
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import re
import shutil
import subprocess
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import casadi as ca

from smcdesign import __version__
from smcdesign._core.io import atomic_write_text, json_safe
from smcdesign.controllers.base import DiscreteController
from smcdesign.design.gaintable import GAIN_COLUMNS, GainTable

__all__ = [
    "gain_table_csv",
    "gain_table_json",
    "gain_table_header",
    "write_gain_table",
    "ControllerCode",
    "generate_controller_c",
    "study_controller_c",
    "harness_source",
    "find_c_compiler",
    "compile_c",
    "C_FLAGS",
]

#: Default compiler flags: strict C99, all warnings as errors, no FMA contraction (so the
#: compiled step reproduces the double-precision evaluation of CasADi's virtual machine).
C_FLAGS = ("-std=c99", "-O2", "-Wall", "-Werror", "-pedantic", "-ffp-contract=off")

_CASADI_VERSION = str(getattr(ca, "__version__", "unknown"))

#: Columns that are grid axes (not tabulated values).
_AXES = ("payload_kg", "amplitude_m", "frequency_hz")
#: Columns of the lookup struct of the C header.
_STRUCT = ("lambda_per_s", "phi_rad_per_s", "eta_V", "K_fixed_V", "K_mean_V", "K_peak_V")


def _ident(text: str) -> str:
    if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", text):
        raise ValueError(f"not a valid C identifier: {text!r}")
    return text


# ---------------------------------------------------------------------------------------
# gain table
# ---------------------------------------------------------------------------------------
def gain_table_csv(table: GainTable) -> str:
    """CSV text: ``# key: value`` metadata lines, a header row, one row per condition."""
    buf = io.StringIO()
    md = table.metadata
    for key in ("package", "version", "study", "parameter_sha256", "sample_time_s",
                "gain_law", "pairing", "t_final_s", "t_start_s", "reference_mode"):
        if key in md:
            buf.write(f"# {key}: {md[key]}\n")
    buf.write("# units: " + ", ".join(f"{k} [{u}]" for k, u in GAIN_COLUMNS.items()) + "\n")
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(list(GAIN_COLUMNS))
    for r in table.rows:
        w.writerow([repr(float(getattr(r, k))) for k in GAIN_COLUMNS])
    return buf.getvalue()


def gain_table_json(table: GainTable) -> str:
    """JSON text of :meth:`GainTable.to_dict` (non-finite numbers → null)."""
    return json.dumps(json_safe(table.to_dict()), indent=2, sort_keys=False) + "\n"


def _c_double(x: float) -> str:
    if math.isnan(x):
        return "NAN"
    if math.isinf(x):
        return "INFINITY" if x > 0 else "(-INFINITY)"
    s = repr(float(x))
    if "e" not in s and "." not in s and "inf" not in s:
        s += ".0"
    return s


def _c_array(name: str, size: str, values: Sequence[float]) -> str:
    body = ", ".join(_c_double(v) for v in values)
    return f"static const double {name}[{size}] = {{{body}}};\n"


def gain_table_header(table: GainTable, *, prefix: str = "smc_gains") -> str:
    """C99 header with the table as ``static const`` arrays and an inline lookup.

    The values are written with 17 significant digits (exact double round trip).
    """
    p = _ident(prefix)
    P = p.upper()
    md = table.metadata
    n = (len(table.payload_kg), len(table.amplitude_m), len(table.frequency_hz))
    rows = len(table.rows)
    if rows != n[0] * n[1] * n[2]:
        raise ValueError(f"gain table has {rows} rows, expected {n[0] * n[1] * n[2]}")
    values = {k: [float(getattr(r, k)) for r in table.rows] for k in GAIN_COLUMNS}
    need_math = any(not math.isfinite(v) for vs in values.values() for v in vs)
    out = io.StringIO()
    out.write(
        f"/* {p}.h: gain table of the sliding mode controller.\n"
        f" *\n"
        f" * Generated by smcdesign {md.get('version', __version__)} from study "
        f"'{md.get('study', '?')}'.\n"
        f" * sha256 of the plant/friction parameters: {md.get('parameter_sha256', '?')}\n"
        f" * Sample time {md.get('sample_time_s', '?')} s; gain law "
        f"{md.get('gain_law', '?')} ({md.get('pairing', '?')} pairing).\n"
        f" *\n"
        f" * Grid: payload [kg] x sine amplitude [m] x frequency [Hz]; the value arrays are\n"
        f" * row-major over (payload, amplitude, frequency), frequency fastest:\n"
        f" *   index = (i_payload * {P}_N_AMPLITUDE + i_amplitude) * {P}_N_FREQUENCY"
        f" + i_frequency\n"
        f" * Units: " + ", ".join(f"{k} [{u}]" for k, u in GAIN_COLUMNS.items()) + ".\n"
        f" * K_mean_V, K_peak_V, rms_error_nm, max_error_nm are simulated statistics.\n"
        f" */\n"
        f"#ifndef {P}_H\n#define {P}_H\n\n#include <stddef.h>\n"
    )
    if need_math:
        out.write("#include <math.h>\n")
    out.write(
        f"\n#define {P}_VERSION \"{md.get('version', __version__)}\"\n"
        f"#define {P}_SHA256 \"{md.get('parameter_sha256', '')}\"\n"
        f"#define {P}_N_PAYLOAD {n[0]}\n#define {P}_N_AMPLITUDE {n[1]}\n"
        f"#define {P}_N_FREQUENCY {n[2]}\n#define {P}_N_ROWS {rows}\n\n"
    )
    out.write("/* grid axes (increasing) */\n")
    out.write(_c_array(f"{p}_payload_kg", f"{P}_N_PAYLOAD", table.payload_kg))
    out.write(_c_array(f"{p}_amplitude_m", f"{P}_N_AMPLITUDE", table.amplitude_m))
    out.write(_c_array(f"{p}_frequency_hz", f"{P}_N_FREQUENCY", table.frequency_hz))
    out.write("\n/* tabulated values, one per grid point */\n")
    for k, u in GAIN_COLUMNS.items():
        if k in _AXES:
            continue
        out.write(f"/* {k} [{u}] */\n")
        out.write(_c_array(f"{p}_{k}", f"{P}_N_ROWS", values[k]))
    out.write("\n/** Recommended design at one grid point. */\ntypedef struct {\n")
    for k in _STRUCT:
        out.write(f"    double {k}; /* [{GAIN_COLUMNS[k]}] */\n")
    out.write(f"}} {p}_t;\n\n")
    out.write(
        f"/**\n * Index of the entry of the increasing array grid[0..n-1] nearest to x\n"
        f" * (ties go to the lower entry; x outside the grid clamps to an end).\n */\n"
        f"static inline size_t {p}_nearest(const double *grid, size_t n, double x)\n{{\n"
        f"    size_t i, best = 0;\n"
        f"    for (i = 1; i < n; ++i) {{\n"
        f"        double d_best = x - grid[best];\n"
        f"        double d_i = x - grid[i];\n"
        f"        if (d_best < 0.0) d_best = -d_best;\n"
        f"        if (d_i < 0.0) d_i = -d_i;\n"
        f"        if (d_i < d_best) best = i;\n"
        f"    }}\n    return best;\n}}\n\n"
        f"/**\n * Row index of the grid point nearest to (payload_kg [kg], amplitude_m [m],\n"
        f" * frequency_hz [Hz]), each axis rounded independently.\n */\n"
        f"static inline size_t {p}_index(double payload_kg, double amplitude_m, "
        f"double frequency_hz)\n{{\n"
        f"    size_t i = {p}_nearest({p}_payload_kg, {P}_N_PAYLOAD, payload_kg);\n"
        f"    size_t j = {p}_nearest({p}_amplitude_m, {P}_N_AMPLITUDE, amplitude_m);\n"
        f"    size_t k = {p}_nearest({p}_frequency_hz, {P}_N_FREQUENCY, frequency_hz);\n"
        f"    return (i * {P}_N_AMPLITUDE + j) * {P}_N_FREQUENCY + k;\n}}\n\n"
        f"/**\n * Recommended lambda [1/s], phi [rad/s], eta [V], fixed-K equivalent [V] and\n"
        f" * the simulated mean/peak variable gain [V] at the tabulated operating\n"
        f" * condition nearest to the arguments (no interpolation).\n */\n"
        f"static inline {p}_t {p}_lookup(double payload_kg, double amplitude_m, "
        f"double frequency_hz)\n{{\n"
        f"    size_t r = {p}_index(payload_kg, amplitude_m, frequency_hz);\n"
        f"    {p}_t g;\n"
    )
    for k in _STRUCT:
        out.write(f"    g.{k} = {p}_{k}[r];\n")
    out.write(f"    return g;\n}}\n\n#endif /* {P}_H */\n")
    return out.getvalue()


def write_gain_table(table: GainTable, path: str | os.PathLike[str], *,
                     prefix: str = "smc_gains") -> Path:
    """Write ``table`` as CSV, JSON or C header according to the suffix of ``path``."""
    target = Path(path)
    suffix = target.suffix.lower()
    if suffix == ".csv":
        text = gain_table_csv(table)
    elif suffix == ".json":
        text = gain_table_json(table)
    elif suffix == ".h":
        text = gain_table_header(table, prefix=prefix)
    else:
        raise ValueError(
            f"unsupported gain-table format {target.suffix!r} for {target}: use .csv, .json "
            "or .h"
        )
    return atomic_write_text(target, text)


# ---------------------------------------------------------------------------------------
# controller C code
# ---------------------------------------------------------------------------------------
class ControllerCode:
    """Paths and layout of a generated controller (see :func:`generate_controller_c`)."""

    def __init__(self, directory: Path, name: str, source: Path, header: Path,
                 harness: Path | None, metadata: Path, n_state: int, n_log: int):
        self.directory = directory
        self.name = name
        self.source = source
        self.header = header
        self.harness = harness
        self.metadata = metadata
        self.n_state = n_state
        self.n_log = n_log

    def sources(self) -> list[Path]:
        """C files to compile for the harness program."""
        return [self.source] + ([self.harness] if self.harness else [])

    def files(self) -> list[Path]:
        """Every file written: source, header, metadata JSON and (if any) the harness."""
        return [self.source, self.header, self.metadata] + (
            [self.harness] if self.harness else [])

    def __repr__(self) -> str:
        return f"ControllerCode({self.name!r} in {str(self.directory)!r})"


def harness_source(name: str, n_state: int, n_log: int) -> str:
    """C source of the stdin/stdout harness around the generated step ``name``."""
    name = _ident(name)
    return f"""/* {name}_main.c: test harness of the generated controller step {name}.
 *
 * Generated by smcdesign {__version__}.
 * Input (stdin, whitespace separated): the {n_state} initial controller states, then for
 * every sample k the measured slide position y [m] and the reference r [m], r_dot [m/s],
 * r_ddot [m/s^2].
 * Output (stdout): one line per sample: v [V], the {n_state} next states, the {n_log} logs,
 * all printed with %.17g (exact double round trip). The state is carried from sample to
 * sample.
 * Build:  cc -std=c99 -O2 -Wall -Werror -pedantic {name}.c {name}_main.c -lm -o {name}
 */
#include <stdio.h>
#include <stdlib.h>
#include "{name}.h"

#define NX {n_state}
#define NLOG {n_log}

int main(void)
{{
    casadi_real xc[NX], xn[NX], v, log_[NLOG > 0 ? NLOG : 1], y, ref[3];
    const casadi_real *arg[{name}_SZ_ARG];
    casadi_real *res[{name}_SZ_RES];
    casadi_int iw[{name}_SZ_IW > 0 ? {name}_SZ_IW : 1];
    casadi_real w[{name}_SZ_W > 0 ? {name}_SZ_W : 1];
    int i, mem;

    for (i = 0; i < NX; ++i) {{
        if (scanf("%lf", &xc[i]) != 1) {{
            fprintf(stderr, "{name}: expected %d initial states\\n", NX);
            return 2;
        }}
    }}
    mem = {name}_checkout();
    while (scanf("%lf %lf %lf %lf", &y, &ref[0], &ref[1], &ref[2]) == 4) {{
        arg[0] = xc;
        arg[1] = &y;
        arg[2] = ref;
        res[0] = xn;
        res[1] = &v;
        res[2] = log_;
        if ({name}(arg, res, iw, w, mem) != 0) {{
            fprintf(stderr, "{name}: evaluation failed\\n");
            {name}_release(mem);
            return 1;
        }}
        printf("%.17g", v);
        for (i = 0; i < NX; ++i) printf(" %.17g", xn[i]);
        for (i = 0; i < NLOG; ++i) printf(" %.17g", log_[i]);
        printf("\\n");
        for (i = 0; i < NX; ++i) xc[i] = xn[i];
    }}
    {name}_release(mem);
    return 0;
}}
"""


def generate_controller_c(
    controller: DiscreteController,
    directory: str | os.PathLike[str],
    *,
    name: str | None = None,
    with_main: bool = True,
    metadata: dict[str, Any] | None = None,
) -> ControllerCode:
    """Generate C code of ``controller.step_function()`` into ``directory``.

    Files: ``<name>.c`` and ``<name>.h`` (CasADi ``CodeGenerator``, ``with_header``;
    entry point ``int <name>(const double** arg, double** res, long long* iw, double* w,
    int mem)`` with ``arg = {xc, &y, ref}``, ``res = {xc_next, &v, log}``),
    ``<name>_main.c`` (harness, :func:`harness_source`) and ``<name>.json`` (state and log
    names, design values, package version, ``metadata``).
    """
    if not isinstance(controller, DiscreteController):
        raise TypeError(
            f"controller must be a DiscreteController, got {type(controller).__name__}"
        )
    fn = controller.step_function()
    nm = _ident(name or fn.name())
    if nm != fn.name():
        ins = [ca.SX.sym(fn.name_in(i), fn.sparsity_in(i)) for i in range(fn.n_in())]
        fn = ca.Function(nm, ins, fn.call(ins), fn.name_in(), fn.name_out())
    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    nx = int(fn.size1_in(0))
    nlog = int(fn.size1_out(2))
    # generate into a scratch folder, then move atomically
    cg = ca.CodeGenerator(f"{nm}.c", {"with_header": True})
    cg.add(fn)
    tmp = Path(tempfile.mkdtemp(prefix=".cg-", dir=out))
    try:
        cg.generate(str(tmp) + os.sep)
        src_text = (tmp / f"{nm}.c").read_text(encoding="utf-8")
        hdr_text = (tmp / f"{nm}.h").read_text(encoding="utf-8")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    banner = (f"/* Controller '{controller.name}' generated by smcdesign {__version__} "
              f"(CasADi {_CASADI_VERSION}). */\n")
    source = atomic_write_text(out / f"{nm}.c", banner + src_text)
    header = atomic_write_text(out / f"{nm}.h", banner + hdr_text)
    harness = None
    if with_main:
        harness = atomic_write_text(out / f"{nm}_main.c", harness_source(nm, nx, nlog))
    meta = {
        "package": "smcdesign",
        "version": __version__,
        "casadi_version": _CASADI_VERSION,
        "function": nm,
        "signature": str(fn),
        "inputs": {"xc": list(controller.state_names) or ["unused"], "y": "m",
                   "ref": ["r [m]", "r_dot [m/s]", "r_ddot [m/s^2]"]},
        "outputs": {"xc_next": list(controller.state_names) or ["unused"], "v": "V",
                    "log": list(controller.log_names)},
        "sample_time_s": controller.T,
        "design": controller.describe(),
        **(metadata or {}),
    }
    meta_path = atomic_write_text(out / f"{nm}.json",
                                  json.dumps(json_safe(meta), indent=2, default=str) + "\n")
    return ControllerCode(out, nm, source, header, harness, meta_path, nx, nlog)


def study_controller_c(
    study: Any,
    directory: str | os.PathLike[str],
    *,
    name: str | None = None,
    with_main: bool = True,
) -> ControllerCode:
    """C code of the controller of a study's default design (``smcdesign codegen``).

    The design point is :func:`smcdesign.design.design_point` at the study's
    ``[analysis] payload_kg``; the metadata JSON also records the study name, its
    parameter hash and the design point. See :func:`generate_controller_c`.
    """
    from smcdesign.design import design_point

    pt = design_point(study, payload_kg=study.analysis.payload_kg)
    return generate_controller_c(
        pt.controller(), directory, name=name, with_main=with_main,
        metadata={"study": study.name, "parameter_sha256": study.parameter_hash(),
                  "design_point": pt.to_dict()},
    )


def find_c_compiler() -> str | None:
    """Path of the system C compiler: ``$CC``, else ``cc``, ``gcc`` or ``clang``."""
    env = os.environ.get("CC")
    if env and shutil.which(env):
        return shutil.which(env)
    for cand in ("cc", "gcc", "clang"):
        found = shutil.which(cand)
        if found:
            return found
    return None


def compile_c(
    sources: Sequence[str | os.PathLike[str]],
    output: str | os.PathLike[str],
    *,
    flags: Sequence[str] = C_FLAGS,
    compile_only: bool = False,
    compiler: str | None = None,
    libs: Sequence[str] = ("-lm",),
) -> Path:
    """Compile C ``sources`` to ``output`` (executable, or object with ``compile_only``).

    Raises
    ------
    RuntimeError
        No compiler found, or the compiler failed (its diagnostics are in the message).
    """
    cc = compiler or find_c_compiler()
    if cc is None:
        raise RuntimeError("no C compiler found (set CC or install cc/gcc/clang)")
    cmd = [cc, *flags]
    if compile_only:
        cmd.append("-c")
    cmd += [str(s) for s in sources] + ["-o", str(output)]
    if not compile_only:
        cmd += list(libs)
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        raise RuntimeError(
            f"C compilation failed ({' '.join(cmd)}):\n{proc.stdout}{proc.stderr}"
        )
    if proc.stderr.strip():  # -Werror turns warnings into errors; anything left is a note
        raise RuntimeError(f"C compiler printed diagnostics ({' '.join(cmd)}):\n{proc.stderr}")
    return Path(output)
