"""``smcdesign identify``: logger files, --scale by column name, --columns, --bootstrap.

The data are generated here from a known Stribeck map; the fitted values are compared
with it, and the JSON's units with the file's units row.
"""

from __future__ import annotations

import io
import json

import numpy as np
import pytest
from scipy.io import savemat

from smcdesign.cli import main
from smcdesign.identification import StaticFrictionParams

TRUTH = StaticFrictionParams(fc=1.0, fs=1.5, vs=0.01, sigma2=0.4)
V = np.concatenate([-np.geomspace(1e-3, 1, 30), np.geomspace(1e-3, 1, 30)]).tolist()  # rad/s
F = TRUTH.steady_state(np.array(V)).tolist()  # N·m, noise-free
#: Noise-free data: the fit recovers the map to solver accuracy; 1e-3 leaves room for the
#: vs grid/profile tolerance of the static fit.
REL = 1e-3


def _semicolon_mrad(tmp_path):
    """`;`-separated, decimal commas, a units row, velocity in mrad/s."""
    rows = ["speed_mrad;torque", "mrad/s;N·m"]
    rows += [f"{float(v) * 1e3!r};{f!r}".replace(".", ",") for v, f in zip(V, F, strict=True)]
    p = tmp_path / "logger.csv"
    p.write_text("\n".join(rows) + "\n", encoding="utf-8")
    return p


def test_static_from_a_logger_file_with_scale_by_column_name(tmp_path, capsys):
    src, out = _semicolon_mrad(tmp_path), tmp_path / "fit.json"
    rc = main(["identify", "static", str(src), "--velocity-col", "speed_mrad", "--force-col",
               "torque", "--scale", "speed_mrad=1e-3", "--out", str(out)])
    text = capsys.readouterr()
    assert rc == 0, text.err
    d = json.loads(out.read_text())
    assert d["units"]["velocity"] == "rad/s" and d["units"]["force"] == "N·m"
    for k in ("fc", "fs", "vs", "sigma2"):
        assert d["params"][k] == pytest.approx(getattr(TRUTH, k), rel=REL), k
    assert d["quality"]["fit_percent"] > 99.9  # noise-free: residuals are round-off
    assert "fit " in text.out and " %" in text.out


def test_units_row_reaches_the_json_and_the_plot_labels(tmp_path, capsys):
    rows = ["v,f", "mm/s,N"] + [f"{v!r},{f!r}" for v, f in zip(V, F, strict=True)]
    src = tmp_path / "lin.csv"
    src.write_text("\n".join(rows) + "\n")
    out, plot = tmp_path / "fit.json", tmp_path / "fit.svg"
    rc = main(["identify", "static", str(src), "--velocity-col", "v", "--force-col", "f",
               "--out", str(out), "--plot", str(plot)])
    err = capsys.readouterr().err
    assert rc == 0, err
    assert "column 'v' is in mm/s" in err  # used unscaled: the warning says how to scale
    assert json.loads(out.read_text())["units"] == {"velocity": "mm/s", "force": "N"}
    svg = plot.read_text()
    assert "mm/s" in svg


def test_mat_matrix_columns_named_on_the_command_line(tmp_path, capsys):
    buf = io.BytesIO()
    savemat(buf, {"log": np.column_stack([np.zeros(len(V)), V, F])})
    src = tmp_path / "log.mat"
    src.write_bytes(buf.getvalue())
    for cols in (["--columns", "log=,v,f", "--velocity-col", "v", "--force-col", "f"],
                 ["--velocity-col", "log[2]", "--force-col", "log[3]"]):
        out = tmp_path / "fit.json"
        assert main(["identify", "static", str(src), *cols, "--out", str(out)]) == 0
        assert json.loads(out.read_text())["params"]["fs"] == pytest.approx(1.5, rel=REL)
        out.unlink()
    capsys.readouterr()


def test_bootstrap_from_the_cli(tmp_path, capsys):
    rng = np.random.default_rng(3)
    rows = ["v,f"] + [f"{v!r},{f + 0.01 * rng.normal()!r}" for v, f in zip(V, F, strict=True)]
    src = tmp_path / "noisy.csv"
    src.write_text("\n".join(rows) + "\n")
    out = tmp_path / "fit.json"
    rc = main(["identify", "static", str(src), "--velocity-col", "v", "--force-col", "f",
               "--bootstrap", "12", "--seed", "1", "--out", str(out)])
    assert rc == 0, capsys.readouterr().err
    d = json.loads(out.read_text())
    assert d["fit"]["bootstrap"]["resamples"] == 12
    assert d["fit"]["bootstrap"]["spread"] == "scaled MAD"
    assert all(np.isfinite(d["stderr"][k]) and d["stderr"][k] > 0 for k in ("fc", "sigma2"))


@pytest.mark.parametrize(("extra", "pattern"), [
    (["--scale", "speed=2"], r"--scale: unknown signal 'speed'; use a signal \(velocity, "
                             r"force\) or its column \(speed_mrad, torque\)"),
    (["--columns", "nope"], r"--columns expects MATRIX=NAME"),
    (["--bootstrap", "-1"], r"--bootstrap must be an integer >= 0, got '-1'"),
])
def test_bad_loading_options_one_line_exit_2(tmp_path, capsys, extra, pattern):
    import re

    src, out = _semicolon_mrad(tmp_path), tmp_path / "fit.json"
    capsys.readouterr()
    rc = main(["identify", "static", str(src), "--velocity-col", "speed_mrad", "--force-col",
               "torque", *extra, "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 2
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert re.search(pattern, lines[-1]), err
    assert not out.exists()
