"""Drive fit on the real EMPS benchmark (IDIM-LS processing), data in tests/data/emps/.

Reference: A. Janot, M. Gautier, M. Brunot, "Data Set and Reference Models of EMPS",
Nonlinear System Identification Benchmarks workshop, 2019 (see tests/data/emps/README.md).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import scipy.io

from smcdesign.cli import main
from smcdesign.identification import DriveFit
from smcdesign.identification.data import load_data

EMPS = Path(__file__).resolve().parents[1] / "data" / "emps"
# published IDIM-LS estimates on DATA_EMPS.mat
REF = {"inertia": 95.1089, "viscous": 203.5034, "coulomb": 20.3935, "offset": -3.1648}
TOL = {"inertia": 0.02, "viscous": 0.03, "coulomb": 0.05}
PUBLISHED_CTV_ERROR = 5.98  # % relative force error on DATA_EMPS_PULSES.mat
COLS = {"time": "t", "position": "qm", "force": "vir"}


def _gtau(name: str) -> float:
    return float(scipy.io.loadmat(EMPS / name)["gtau"].squeeze())


def _record(name: str):
    """Force = gtau · vir [N] through load_data's scale."""
    return load_data(EMPS / name, COLS, scale={"force": _gtau(name)})


def test_emps_idim_matches_published_estimates():
    fit = DriveFit(processing="idim").fit(_record("DATA_EMPS.mat"))
    p = fit.params_
    for name, tol in TOL.items():
        assert abs(p[name] - REF[name]) / REF[name] < tol, (name, p[name])
    assert p["offset"] == pytest.approx(REF["offset"], abs=0.2)
    r = fit.result_
    assert r.success and r.cutoff_hz == pytest.approx(100.0, rel=1e-3) and r.decimation == 10
    assert fit.condition_number_ < 100
    # direct validation: published relative force error 4.08 %
    rel = 100 * np.linalg.norm(r.residuals) / np.linalg.norm(r.force)
    assert rel == pytest.approx(4.08, abs=0.5)
    d = r.to_dict()
    assert d["fit"]["processing"] == "idim" and d["fit"]["decimation"] == 10


def test_emps_force_computed_in_test_equals_scaled_load():
    m = scipy.io.loadmat(EMPS / "DATA_EMPS.mat")
    data = {"time": m["t"].ravel(), "position": m["qm"].ravel(),
            "force": (m["gtau"] * m["vir"]).ravel()}
    a = DriveFit(processing="idim").fit(data).params_
    b = DriveFit(processing="idim").fit(_record("DATA_EMPS.mat")).params_
    for k in REF:
        assert a[k] == pytest.approx(b[k], rel=1e-12)


def test_emps_cross_validation_error():
    fit = DriveFit(processing="idim").fit(_record("DATA_EMPS.mat"))
    assert fit.validate(_record("DATA_EMPS_PULSES.mat")) == pytest.approx(
        PUBLISHED_CTV_ERROR, abs=0.5)


def _npz(tmp_path: Path, name: str) -> Path:
    m = scipy.io.loadmat(EMPS / name)
    out = tmp_path / (Path(name).stem + ".npz")
    np.savez(out, t=m["t"].ravel(), qm=m["qm"].ravel(), force=(m["gtau"] * m["vir"]).ravel())
    return out


def test_emps_cli_validate(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("MPLBACKEND", "Agg")
    est, val = _npz(tmp_path, "DATA_EMPS.mat"), _npz(tmp_path, "DATA_EMPS_PULSES.mat")
    out = tmp_path / "emps.json"
    rc = main(["identify", "drive", str(est), "--time-col", "t", "--position-col", "qm",
               "--force-col", "force", "--processing", "idim", "--validate", str(val),
               "--out", str(out)])
    assert rc == 0
    assert "relative force error" in capsys.readouterr().out
    d = json.loads(out.read_text())
    assert d["kind"] == "drive-fit" and d["fit"]["processing"] == "idim"
    for name, tol in TOL.items():
        assert abs(d["params"][name] - REF[name]) / REF[name] < tol
    v = d["validation"]
    assert v["data"] == str(val)
    assert v["relative_force_error_percent"] == pytest.approx(PUBLISHED_CTV_ERROR, abs=0.5)
