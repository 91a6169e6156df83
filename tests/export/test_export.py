"""Export (gain tables, C code of the controller) and the analyze/gains/codegen commands."""

from __future__ import annotations

import csv
import json
import math
import subprocess

import numpy as np
import pytest

from smcdesign import __version__, cli
from smcdesign.design import (
    DEFAULT_STUDY,
    GAIN_COLUMNS,
    GainRow,
    GainTable,
    design_point,
    load_study,
)
from smcdesign.export.ccode import (
    C_FLAGS,
    compile_c,
    find_c_compiler,
    generate_controller_c,
)
from smcdesign.export.tables import (
    gain_table_csv,
    gain_table_header,
    gain_table_json,
    write_gain_table,
)
from smcdesign.sim import ClosedLoop
from smcdesign.sim.references import Sine

STRICT = ("-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-pedantic")

needs_cc = pytest.mark.skipif(find_c_compiler() is None, reason="no C compiler")


def _synthetic_table() -> GainTable:
    pay, amp, frq = (0.0, 5.0), (1e-6,), (1.0, 2.0, 4.0)
    rows = []
    i = 0
    for p in pay:
        for a in amp:
            for f in frq:
                vals = {k: 0.1 * i + 0.001 * j + 1.0 / 3.0 for j, k in enumerate(GAIN_COLUMNS)}
                vals.update(payload_kg=p, amplitude_m=a, frequency_hz=f)
                if i == 2:
                    vals["gain_margin_db"] = math.nan  # e.g. an unstable design point
                rows.append(GainRow(**vals))
                i += 1
    meta = {"package": "smcdesign", "version": __version__, "study": "synthetic",
            "parameter_sha256": "ab" * 32, "sample_time_s": 2e-4, "gain_law": "variable",
            "pairing": "causal"}
    return GainTable(rows=tuple(rows), payload_kg=pay, amplitude_m=amp, frequency_hz=frq,
                     metadata=meta)


def _run(exe, stdin: str = "") -> str:
    return subprocess.run([str(exe)], input=stdin, capture_output=True, text=True,
                          check=True).stdout


# ---------------------------------------------------------------------------------------
# gain tables
# ---------------------------------------------------------------------------------------
def test_gain_table_csv_and_json_round_trip():
    tab = _synthetic_table()
    text = gain_table_csv(tab)
    assert "# parameter_sha256: " + "ab" * 32 in text
    body = [line for line in text.splitlines() if not line.startswith("#")]
    rows = list(csv.DictReader(body))
    assert list(rows[0]) == list(GAIN_COLUMNS)
    for r, row in zip(tab.rows, rows, strict=True):
        for k in GAIN_COLUMNS:
            a, b = float(row[k]), float(getattr(r, k))
            assert a == b or (math.isnan(a) and math.isnan(b))  # repr: exact round trip
    d = json.loads(gain_table_json(tab))
    assert d["metadata"]["version"] == __version__
    assert d["metadata"]["parameter_sha256"] == "ab" * 32
    assert d["units"] == GAIN_COLUMNS
    assert d["axes"]["frequency_hz"] == [1.0, 2.0, 4.0]
    assert d["rows"][2]["gain_margin_db"] is None  # NaN → null (valid JSON)
    assert d["rows"][5]["rms_error_nm"] == tab.rows[5].rms_error_nm


@needs_cc
def test_gain_table_header_compiles_and_lookup_matches(tmp_path):
    tab = _synthetic_table()
    hdr = write_gain_table(tab, tmp_path / "smc_gains.h")
    probes = [(r.payload_kg, r.amplitude_m, r.frequency_hz) for r in tab.rows]
    probes += [(-1.0, 0.0, 0.0), (2.4, 3e-6, 1.5), (2.6, 1e-6, 2.9), (100.0, 1.0, 100.0)]
    calls = "\n".join(
        f"    g = smc_gains_lookup({p!r}, {a!r}, {f!r});\n"
        f'    printf("%zu %.17g %.17g %.17g %.17g %.17g %.17g\\n", '
        f"smc_gains_index({p!r}, {a!r}, {f!r}), g.lambda_per_s, g.phi_rad_per_s, g.eta_V, "
        f"g.K_fixed_V, g.K_mean_V, g.K_peak_V);"
        for p, a, f in probes
    )
    src = tmp_path / "main.c"
    src.write_text(
        f'#include <stdio.h>\n#include "{hdr.name}"\nint main(void)\n{{\n'
        f"    smc_gains_t g;\n{calls}\n"
        "    printf(\"%d %s\\n\", SMC_GAINS_N_ROWS, SMC_GAINS_SHA256);\n"
        "    return isnan(smc_gains_gain_margin_db[2]) ? 0 : 1;\n}\n",
        encoding="utf-8")
    exe = compile_c([src], tmp_path / "lookup", flags=STRICT)
    lines = _run(exe).splitlines()
    assert lines[-1] == f"6 {'ab' * 32}"

    def nearest(grid, x):  # ties go to the lower entry, as documented
        d = [abs(x - g) for g in grid]
        return d.index(min(d))

    for (p, a, f), line in zip(probes, lines[:-1], strict=True):
        i = (nearest(tab.payload_kg, p) * len(tab.amplitude_m) + nearest(tab.amplitude_m, a)
             ) * len(tab.frequency_hz) + nearest(tab.frequency_hz, f)
        got = line.split()
        assert int(got[0]) == i
        r = tab.rows[i]
        expect = [r.lambda_per_s, r.phi_rad_per_s, r.eta_V, r.K_fixed_V, r.K_mean_V,
                  r.K_peak_V]
        assert [float(x) for x in got[1:]] == expect  # %.17g: exact


def test_gain_table_writer_rejects_bad_suffix_and_prefix(tmp_path):
    tab = _synthetic_table()
    with pytest.raises(ValueError, match=r"\.csv, \.json or \.h"):
        write_gain_table(tab, tmp_path / "t.xlsx")
    assert not (tmp_path / "t.xlsx").exists()
    with pytest.raises(ValueError, match="C identifier"):
        gain_table_header(tab, prefix="9bad")
    assert "static inline my_t my_lookup" in gain_table_header(tab, prefix="my")


# ---------------------------------------------------------------------------------------
# controller C code
# ---------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def study():
    return load_study()


@needs_cc
def test_generated_controller_matches_python_over_a_closed_loop_run(tmp_path, study):
    pt = design_point(study)
    ctrl = pt.controller()
    assert ctrl.params.gain == "variable" and ctrl.params.kalman is not None
    code = generate_controller_c(ctrl, tmp_path / "gen")
    exe = compile_c(code.sources(), tmp_path / "harness", flags=C_FLAGS)  # -Wall -Werror
    # record y and the reference from a closed-loop run (noise, quantization, delay)
    ref = Sine(1e-6, 2.0)
    N = 1500
    res = ClosedLoop(pt.plant_true, ctrl, study.instruments).run(n_steps=N, reference=ref)
    t = res.t[:-1]
    r, rd, rdd = ref.evaluate(t)
    y = res.signals["y"]
    x0 = ctrl.initial_state(0.0)
    stdin = " ".join(f"{v:.17g}" for v in x0) + "\n" + "\n".join(
        f"{a:.17g} {b:.17g} {c:.17g} {d:.17g}"
        for a, b, c, d in zip(y, r, rd, rdd, strict=True)) + "\n"
    out = np.array([[float(x) for x in line.split()] for line in _run(exe, stdin).splitlines()])
    assert out.shape == (N, 1 + ctrl.nc + len(ctrl.log_names))
    # the Python step, fed the same sequence
    xc = x0
    V, X, LOG = [], [], []
    for k in range(N):
        xc, v, lg = ctrl.step(xc, y[k], [r[k], rd[k], rdd[k]])
        V.append(v)
        X.append(xc)
        LOG.append(lg)
    V, X, LOG = np.array(V), np.array(X), np.array(LOG)
    # same IEEE operations in the same order (no FMA contraction): agreement to 1e-12
    # relative to each signal's range (in practice bit-identical)
    err_v = np.max(np.abs(out[:, 0] - V)) / np.max(np.abs(V))
    scale = np.maximum(np.max(np.abs(X), axis=0), 1e-300)
    err_x = np.max(np.abs(out[:, 1:1 + ctrl.nc] - X) / scale)
    err_log = np.max(np.abs(out[:, 1 + ctrl.nc:] - LOG) / np.maximum(
        np.max(np.abs(LOG), axis=0), 1e-300))
    assert err_v <= 1e-12 and err_x <= 1e-12 and err_log <= 1e-12
    # ... and the command the simulated loop applied
    assert np.max(np.abs(out[:, 0] - res.signals["v_cmd"])) <= 1e-12 * np.max(np.abs(V))
    meta = json.loads(code.metadata.read_text())
    assert meta["outputs"]["xc_next"] == list(ctrl.state_names)
    assert meta["version"] == __version__


@needs_cc
def test_generated_code_renamed_function_compiles(tmp_path, study):
    pt = design_point(study)
    code = generate_controller_c(pt.controller(), tmp_path, name="my_ctrl", with_main=False)
    assert code.harness is None and code.source.name == "my_ctrl.c"
    compile_c([code.source], tmp_path / "my_ctrl.o", compile_only=True)
    assert "int my_ctrl(" in code.header.read_text()


# ---------------------------------------------------------------------------------------
# command line
# ---------------------------------------------------------------------------------------
@pytest.fixture()
def main(monkeypatch):
    monkeypatch.setattr(cli, "COMMAND_MODULES", ("smcdesign.cli.design",))
    return cli.main


def test_analyze_command(main, tmp_path):
    out = tmp_path / "A.json"
    assert main(["analyze", "--out", str(out)]) == 0
    d = json.loads(out.read_text())
    ed = d["error_dynamics"]
    assert ed["lambda"] == pytest.approx(158.415, rel=1e-4)
    assert all(len(p) == 2 for p in ed["poles"])
    assert ed["poles"][0][0] == pytest.approx(-ed["lambda"], rel=1e-6)
    m = d["margins"]
    assert isinstance(m["gain_margin_db"], float) and isinstance(m["phase_margin_deg"], float)
    assert m["gain_margin_db"] >= 3.0 and m["phase_margin_deg"] >= 30.0  # the design rule
    assert d["discrete_closed_loop"]["max_pole_modulus"] < 1.0
    assert d["robust_certificate"]["feasible"] is True
    assert d["meta"]["version"] == __version__
    assert d["continuous_loop"]["stable"] is True


@needs_cc
def test_gains_command_default_header_compiles(main, tmp_path):
    out = tmp_path / "T.h"
    assert main(["gains", "--out", str(out), "--quiet"]) == 0
    src = tmp_path / "use.c"
    src.write_text('#include "T.h"\n#include <stdio.h>\nint main(void)\n{\n'
                   "    smc_gains_t g = smc_gains_lookup(0.0, 1e-6, 2.0);\n"
                   '    printf("%.17g\\n", g.lambda_per_s);\n    return 0;\n}\n')
    exe = compile_c([src], tmp_path / "use", flags=STRICT)
    assert float(_run(exe)) == pytest.approx(158.415, rel=1e-4)


def _tiny_config(tmp_path):
    text = DEFAULT_STUDY.read_text(encoding="utf-8")
    text = text.replace("payload_kg = [0.0, 5.0]", "payload_kg = [0.0]").replace(
        "amplitude_m = [1e-6, 5e-6]", "amplitude_m = [1e-6]").replace(
        "t_final = 0.4 ", "t_final = 0.15").replace("t_start = 0.1 ", "t_start = 0.05")
    p = tmp_path / "tiny.toml"
    p.write_text(text, encoding="utf-8")
    return p


def test_gains_command_csv_and_json(main, tmp_path):
    cfg = _tiny_config(tmp_path)
    for suffix in (".csv", ".json"):
        out = tmp_path / f"T{suffix}"
        assert main(["gains", "--out", str(out), "--config", str(cfg), "--quiet"]) == 0
    d = json.loads((tmp_path / "T.json").read_text())
    assert len(d["rows"]) == 2 and d["metadata"]["source"] == str(cfg)
    assert len(d["metadata"]["parameter_sha256"]) == 64
    lines = [x for x in (tmp_path / "T.csv").read_text().splitlines() if not x.startswith("#")]
    assert len(lines) == 3


@needs_cc
def test_codegen_command(main, tmp_path):
    out = tmp_path / "code"
    assert main(["codegen", "--out", str(out)]) == 0
    names = sorted(p.name for p in out.iterdir())
    # the firmware export (tests/export/test_firmware.py checks it in depth)
    assert names == ["vgsmc.c", "vgsmc.h", "vgsmc.json", "vgsmc_main.c"]
    compile_c([out / "vgsmc.c", out / "vgsmc_main.c"], tmp_path / "h")


@pytest.mark.parametrize("command,out", [("analyze", "A.json"), ("gains", "T.csv"),
                                         ("codegen", "dir")])
def test_bad_config_exits_2_with_one_line_and_no_output(main, tmp_path, capsys, command, out):
    bad = tmp_path / "bad.toml"
    bad.write_text(DEFAULT_STUDY.read_text(encoding="utf-8").replace(
        "reach_time = 0.005", "reach_time = -1.0"), encoding="utf-8")
    target = tmp_path / out
    assert main([command, "--out", str(target), "--config", str(bad)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    assert "[design] reach_time" in err[0] and err[0].startswith(f"smcdesign {command}: error")
    assert not target.exists()


def test_bad_output_name_exits_2(main, tmp_path, capsys):
    assert main(["gains", "--out", str(tmp_path / "T.xlsx")]) == 2
    assert main(["analyze", "--out", str(tmp_path / "A.txt")]) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 2
    assert list(tmp_path.iterdir()) == []
