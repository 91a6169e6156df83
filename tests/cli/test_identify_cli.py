"""``smcdesign identify static|dynamic|drive``: example data and every bad-input case."""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

import numpy as np
import pytest

from smcdesign.cli import main

DATA = Path(__file__).resolve().parents[2] / "smcdesign" / "data"
STATIC = DATA / "example_static_map.csv"
PRESLIDING = DATA / "example_presliding.npz"
DRIVE = DATA / "example_drive.mat"
TRUTH = json.loads((DATA / "example_truth.json").read_text())

S_ARGS = ["--velocity-col", "velocity_rad_s", "--force-col", "torque_Nm"]
D_ARGS = ["--time-col", "t_s", "--input-col", "torque_Nm", "--position-col", "theta_rad"]
V_ARGS = ["--time-col", "t", "--position-col", "theta", "--force-col", "torque"]


@pytest.fixture(autouse=True)
def _agg(monkeypatch):
    monkeypatch.setenv("MPLBACKEND", "Agg")


def _static_fit(tmp_path: Path) -> Path:
    out = tmp_path / "static.json"
    assert main(["identify", "static", str(STATIC), *S_ARGS, "--asymmetric",
                 "--out", str(out)]) == 0
    return out


def test_static_cli_writes_fit_json_and_plot(tmp_path, capsys):
    out, png = tmp_path / "s.json", tmp_path / "s.png"
    rc = main(["identify", "static", str(STATIC), *S_ARGS, "--asymmetric", "--robust",
               "--out", str(out), "--plot", str(png)])
    assert rc == 0, capsys.readouterr().err
    fit = json.loads(out.read_text())
    assert fit["kind"] == "static-friction-fit" and fit["smcdesign"] == "0.1.0"
    assert set(fit["units"]) == {"velocity", "force"}
    assert {"fc", "fs", "vs", "sigma2"} <= set(fit["params"])
    assert set(fit["params_negative"]) == {"fc", "fs", "vs", "sigma2"}
    assert {"rmse", "r2", "n"} <= set(fit["fit"]) and fit["fit"]["n"] == 24
    fr = TRUTH["friction"]
    assert fit["params"]["fc"] == pytest.approx(fr["fc"], rel=0.03)  # issue tolerance 3 %
    assert fit["params_negative"]["fs"] == pytest.approx(fr["fs_neg"], rel=0.03)
    assert png.read_bytes()[:4] == b"\x89PNG"


def test_symmetric_static_has_no_negative_side(tmp_path):
    out = tmp_path / "s.json"
    assert main(["identify", "static", str(STATIC), *S_ARGS, "--out", str(out)]) == 0
    assert "params_negative" not in json.loads(out.read_text())


def test_dynamic_cli(tmp_path, capsys):
    static = _static_fit(tmp_path)
    out, png = tmp_path / "d.json", tmp_path / "d.png"
    rc = main(["identify", "dynamic", str(PRESLIDING), *D_ARGS, "--static", str(static),
               "--inertia", str(TRUTH["inertia"]), "--out", str(out), "--plot", str(png)])
    assert rc == 0, capsys.readouterr().err
    fit = json.loads(out.read_text())
    assert fit["kind"] == "dynamic-friction-fit"
    assert fit["params"]["sigma0"] == pytest.approx(30.0, rel=0.10)  # issue: 10 %
    assert fit["params"]["sigma1"] == pytest.approx(0.04, rel=0.30)  # issue: 30 %
    assert png.exists()


def test_drive_cli(tmp_path, capsys):
    out = tmp_path / "v.json"
    rc = main(["identify", "drive", str(DRIVE), *V_ARGS, "--out", str(out)])
    assert rc == 0, capsys.readouterr().err
    fit = json.loads(out.read_text())
    assert fit["kind"] == "drive-fit"
    assert set(fit["params"]) == {"inertia", "viscous", "coulomb", "offset"}
    assert fit["params"]["inertia"] == pytest.approx(TRUTH["inertia"], rel=0.02)  # issue: 2 %


# ------------------------------------------------------------------------------------
# bad input: one line on stderr, exit 2, no output file
# ------------------------------------------------------------------------------------
def _write(tmp_path: Path, name: str, text: str) -> str:
    p = tmp_path / name
    p.write_text(text)
    return str(p)


def _unique(tmp_path: Path, stem: str) -> str:
    return f"{stem}{len(list(tmp_path.iterdir()))}.csv"


def _map_csv(tmp_path, rows):
    body = "".join(f"{a},{b}\n" for a, b in rows)
    return _write(tmp_path, _unique(tmp_path, "map"), "v,f\n" + body)


GOOD_ROWS = [(s * v, s * (0.03 + 0.004 * v)) for s in (1, -1) for v in (0.01, 0.1, 0.5, 1, 2, 4)]


def _static_cmd(path, out, *extra):
    return ["identify", "static", path, "--velocity-col", "v", "--force-col", "f",
            "--out", str(out), *extra]


def _ts_csv(tmp_path, t):
    rows = "".join(f"{a},{np.sin(a)},{np.cos(a)}\n" for a in t)
    return _write(tmp_path, _unique(tmp_path, "ts"), "t,u,x\n" + rows)


def _dyn_cmd(path, static, out, *extra):
    return ["identify", "dynamic", path, "--time-col", "t", "--input-col", "u",
            "--position-col", "x", "--static", str(static), "--inertia", "6.7e-5",
            "--out", str(out), *extra]


def _drive_cmd(path, out, *extra):
    return ["identify", "drive", path, "--time-col", "t", "--position-col", "x",
            "--force-col", "u", "--out", str(out), *extra]


def _bad_cases(tmp_path: Path):
    static = _static_fit(tmp_path)
    out = tmp_path / "out.json"
    t = np.arange(100) * 2e-4
    t_dup = t.copy()
    t_dup[40] = t_dup[39]
    t_back = t.copy()
    t_back[60] = t_back[58]
    np.savez(tmp_path / "ragged.npz", t=t, u=t[:-1], x=t)
    wrong_kind = _write(tmp_path, "drive.json", json.dumps({"kind": "drive-fit", "params": {}}))
    return static, out, {
        "missing column": (
            _static_cmd(_write(tmp_path, "m.csv", "vel,f\n1,1\n"), out),
            r"missing column\(s\) 'v' \(velocity\); available columns: 'vel', 'f'"),
        "nan": (
            _static_cmd(_map_csv(tmp_path, GOOD_ROWS[:3] + [(0.7, "nan")] + GOOD_ROWS[3:]), out),
            r"column 'f': row 4 \(line 5\) is not finite"),
        "inf": (_static_cmd(_map_csv(tmp_path, [(1, "inf")] + GOOD_ROWS), out),
                r"row 1 \(line 2\) is not finite"),
        "zero velocity": (_static_cmd(_map_csv(tmp_path, GOOD_ROWS + [(0.0, 0.01)]), out),
                          r"row 13 \(line 14\) has zero velocity"),
        "too few on a side": (
            _static_cmd(_map_csv(tmp_path, GOOD_ROWS[:8]), out, "--asymmetric"),
            r"only 2 point\(s\) with negative velocity"),
        "non-numeric": (_static_cmd(_map_csv(tmp_path, [(1, "abc")] + GOOD_ROWS), out),
                        r"'abc', not a number"),
        "ragged csv": (_static_cmd(_write(tmp_path, "r.csv", "v,f\n1,2\n3\n"), out),
                       r"line 3 \(row 2\) has 1 fields"),
        "lengths differ": (_dyn_cmd(str(tmp_path / "ragged.npz"), static, out),
                           r"different lengths"),
        "duplicate time": (_dyn_cmd(_ts_csv(tmp_path, t_dup), static, out),
                           r"duplicate time stamp at row 41 \(line 42\)"),
        "time backwards": (_drive_cmd(_ts_csv(tmp_path, t_back), out),
                           r"time goes backwards at row 61"),
        "bad inertia": (_dyn_cmd(_ts_csv(tmp_path, t), static, out)[:-4]
                        + ["--inertia", "-3", "--out", str(out)], r"--inertia .* > 0"),
        "static kind": (_dyn_cmd(_ts_csv(tmp_path, t), wrong_kind, out),
                        r"kind is 'drive-fit'"),
        "missing static": (_dyn_cmd(_ts_csv(tmp_path, t), tmp_path / "none.json", out),
                           r"no such fit file"),
        "missing data file": (_static_cmd(str(tmp_path / "nothing.csv"), out),
                              r"no such data file"),
        "unsupported type": (_static_cmd(_write(tmp_path, "x.xlsx", "v,f\n"), out),
                             r"unsupported file type"),
        "bad scale": (_static_cmd(_map_csv(tmp_path, GOOD_ROWS), out, "--scale", "speed=2"),
                      r"unknown signal 'speed'"),
        "out not json": (_static_cmd(_map_csv(tmp_path, GOOD_ROWS), tmp_path / "o.txt"),
                         r"--out must name a \.json"),
        "bad plot format": (
            _static_cmd(_map_csv(tmp_path, GOOD_ROWS), out, "--plot", str(tmp_path / "p.xyz")),
            r"--plot"),
        "drive too short": (_drive_cmd(_ts_csv(tmp_path, t), out),
                            r"too few"),
    }


def test_every_bad_input_is_one_line_exit_2_and_no_output(tmp_path, capsys):
    _static, out, cases = _bad_cases(tmp_path)
    capsys.readouterr()
    for name, (argv, pattern) in cases.items():
        before = {p.name for p in tmp_path.iterdir()}
        rc = main(argv)
        err = capsys.readouterr().err
        assert rc == 2, (name, err)
        lines = [ln for ln in err.splitlines() if ln.strip()]
        assert len(lines) == 1, (name, err)
        assert lines[0].startswith("smcdesign identify: error: "), (name, err)
        assert re.search(pattern, lines[0]), (name, lines[0])
        after = {p.name for p in tmp_path.iterdir()}
        assert after == before, (name, after - before)  # nothing written, no temp files
        assert not out.exists()


def test_output_not_overwritten_on_failure(tmp_path, capsys):
    out = tmp_path / "fit.json"
    out.write_text("previous")
    bad = _map_csv(tmp_path, [(0.0, 1.0)] + GOOD_ROWS)
    assert main(_static_cmd(bad, out)) == 2
    assert out.read_text() == "previous"
    capsys.readouterr()


def test_scale_option_converts_units(tmp_path):
    src = tmp_path / "map_um.csv"
    shutil.copy(STATIC, src)
    text = src.read_text().splitlines()
    rows = [text[0]] + [f"{float(a) * 1e3},{b}" for a, b in (ln.split(",") for ln in text[1:])]
    src.write_text("\n".join(rows) + "\n")  # velocity now in mrad/s
    out = tmp_path / "s.json"
    assert main(["identify", "static", str(src), *S_ARGS, "--asymmetric", "--scale",
                 "velocity=1e-3", "--out", str(out)]) == 0
    assert json.loads(out.read_text())["params"]["vs"] == pytest.approx(0.02, rel=0.2)
