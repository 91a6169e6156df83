"""Issue #11 failures of the drive fit, on a record made here with the EMPS's needs.

The EMPS (a prismatic drive under a position loop, 1 kHz, quantized encoder, noisy force)
needs the IDIM-LS processing: the position must be low-pass filtered before it is
differentiated twice, the force filtered the same way and both decimated in parallel. The
record here is built from known parameters with the same needs: a smooth multi-sine
position (closed form, so velocity and acceleration are exact), the force of the model
``M a + Fv v + Fc sign(v) + offset`` from those exact derivatives plus 1 N rms noise, the
position quantized to 1 µm, sampled at 1 kHz.
"""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest

from smcdesign.cli import main
from smcdesign.errors import FitError
from smcdesign.identification import DriveFit

# EMPS-like values (published IDIM-LS: M 95.1 kg, Fv 203.5 N·s/m, Fc 20.4 N, offset -3.2 N)
TRUE = {"inertia": 95.0, "viscous": 200.0, "coulomb": 20.0, "offset": -3.0}
FS = 1000.0
# Tolerances of the issue for EMPS: inertia 2 %, viscous 3 %, Coulomb 5 %.
TOL = {"inertia": 0.02, "viscous": 0.03, "coulomb": 0.05}


def _record(seed: int = 0, neg_coulomb: float | None = None, duration: float = 20.0):
    t = np.arange(int(duration * FS)) / FS
    amps = (0.05, 0.02, 0.01)  # m
    freqs = (0.3, 0.9, 2.1)  # Hz
    q = sum(a * np.sin(2 * np.pi * f * t + k)
            for k, (a, f) in enumerate(zip(amps, freqs, strict=True)))
    v = sum(a * 2 * np.pi * f * np.cos(2 * np.pi * f * t + k)
            for k, (a, f) in enumerate(zip(amps, freqs, strict=True)))
    acc = sum(-a * (2 * np.pi * f) ** 2 * np.sin(2 * np.pi * f * t + k)
              for k, (a, f) in enumerate(zip(amps, freqs, strict=True)))
    fc_neg = TRUE["coulomb"] if neg_coulomb is None else neg_coulomb
    coul = np.where(v > 0, TRUE["coulomb"], -fc_neg)
    force = TRUE["inertia"] * acc + TRUE["viscous"] * v + coul + TRUE["offset"]
    force = force + np.random.default_rng(seed).normal(0.0, 1.0, t.size)
    qm = np.round(q / 1e-6) * 1e-6
    return {"time": t, "position": qm, "force": force}


def _check(p):
    for k, tol in TOL.items():
        assert abs(p[k] - TRUE[k]) / TRUE[k] < tol, (k, p[k])


def test_emps_like_record_needs_and_gets_the_idim_processing(tmp_path):
    rec = _record()
    fit = DriveFit(processing="idim").fit(rec)
    _check(fit.params_)
    assert fit.params_["offset"] == pytest.approx(TRUE["offset"], abs=0.3)
    path = tmp_path / "emps_like.csv"
    np.savetxt(path, np.column_stack([rec["time"], rec["position"], rec["force"]]),
               delimiter=",", header="t,qm,f", comments="")
    out = tmp_path / "fit.json"
    rc = main(["identify", "drive", str(path), "--time-col", "t", "--position-col", "qm",
               "--force-col", "f", "--processing", "idim", "--out", str(out), "--quiet"])
    assert rc == 0
    _check(json.loads(out.read_text())["params"])


def test_asymmetric_coulomb_and_no_offset_options():
    fit = DriveFit(processing="idim", coulomb="asymmetric").fit(_record(1, neg_coulomb=26.0))
    p = fit.params_
    # the offset is absorbed by the two levels: Fc+ + offset, Fc- - offset
    assert p["coulomb"] == pytest.approx(TRUE["coulomb"] + TRUE["offset"], rel=TOL["coulomb"])
    assert p["coulomb_neg"] == pytest.approx(26.0 - TRUE["offset"], rel=TOL["coulomb"])
    rec = _record(2)
    rec["force"] = rec["force"] - TRUE["offset"]  # a drive without offset
    fit = DriveFit(processing="idim", offset=False).fit(rec)
    _check(fit.params_)
    assert fit.params_["offset"] == 0.0 and "offset" not in fit.stderr_


def test_negative_viscous_refused_constrained_or_flagged(tmp_path, capsys):
    # a drive whose force falls with speed over the record (negative damping, e.g. a wrong
    # sign convention of one channel): the unconstrained viscous comes out < 0
    rec = _record(3)
    rec["force"] = rec["force"] - 2.0 * TRUE["viscous"] * np.gradient(rec["position"],
                                                                        1 / FS)
    with pytest.raises(FitError, match=r"^drive fit refused: viscous = -"):
        DriveFit(processing="idim").fit(rec)
    with warnings.catch_warnings(record=True) as rec_w:
        warnings.simplefilter("always")
        fit = DriveFit(processing="idim", nonnegative=True).fit(rec)
    assert fit.params_["viscous"] == 0.0 and fit.params_["coulomb"] >= 0.0
    assert "bounded least squares: viscous" in fit.result_.message
    assert "held on the bound 0" in fit.result_.message
    assert any("held on the bound 0" in str(w.message) for w in rec_w)
    path = tmp_path / "neg.csv"
    np.savetxt(path, np.column_stack([rec["time"], rec["position"], rec["force"]]),
               delimiter=",", header="t,qm,f", comments="")
    out = tmp_path / "fit.json"
    args = ["identify", "drive", str(path), "--time-col", "t", "--position-col", "qm",
            "--force-col", "f", "--processing", "idim", "--out", str(out), "--quiet"]
    assert main(args) == 2 and not out.exists()
    assert len(capsys.readouterr().err.strip().splitlines()) == 1
    assert main([*args, "--force"]) == 0
    d = json.loads(out.read_text())
    assert any("viscous" in r for r in d["forced"]) and d["params"]["viscous"] < 0
