"""``compare(data)`` of the dynamic and drive fits on a validation record, and the file's
units (a CSV units row) carried by ``identify dynamic`` / ``identify drive`` into the JSON.

Every record is generated here from known parameters by an independent reference:

* presliding: the LuGre mass written out below, integrated by scipy ``solve_ivp`` (Radau,
  rtol 1e-9) over each interval of constant (ZOH) torque — not smcdesign's model or
  integrator; the validation metrics are recomputed from a Radau simulation of the *fitted*
  parameters;
* drive: an analytic position (two sines) and the force ``J a + b v + Fc sign(v) + offset``
  from its analytic derivatives; the validation metrics against the closed form of the
  force error of a changed viscous coefficient.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from smcdesign.cli import main
from smcdesign.identification import DriveFit, DynamicFrictionFit, StaticFrictionParams

# --- presliding (screw units: kg·m², N·m/rad, N·m·s/rad, N·m, rad/s) ---------------------
J = 1e-4
TRUE = {"sigma0": 30.0, "sigma1": 0.1, "sigma2": 0.004, "fc": 0.03, "fs": 0.04, "vs": 0.02}
STATIC = StaticFrictionParams(fc=TRUE["fc"], fs=TRUE["fs"], vs=TRUE["vs"],
                              sigma2=TRUE["sigma2"])
T = 1e-3  # 1 kHz
HOLD = 0.15  # s per torque level
AMPLITUDE = 0.02  # N·m, half the breakaway torque
FIT_LEVELS = np.array([0.0, 0.5, 1.0, 0.5, 0.0, -0.5, -1.0, -0.5, 0.0])
VALIDATION_LEVELS = np.array([0.0, 0.3, 0.8, 0.2, -0.4, -0.9, -0.3, 0.6, 0.1])
COUNT = 1e-5  # rad per encoder count (the presliding range ≈ 6.7e-4 rad ≈ 67 counts)


def _lugre_rhs(_t, x, u, p):
    v, z = x[1], x[2]
    g = p["fc"] + (p["fs"] - p["fc"]) * math.exp(-((v / p["vs"]) ** 2))
    dz = v - p["sigma0"] * abs(v) * z / g
    f = p["sigma0"] * z + p["sigma1"] * dz + p["sigma2"] * v
    return [v, (u - f) / J, dz]


def _presliding(levels, p=TRUE, count=COUNT):
    """Radau positions under ZOH torque steps from rest, quantized to ``count`` (or exact)."""
    n_per = int(round(HOLD / T))
    t = np.arange(levels.size * n_per) * T
    u = np.repeat(AMPLITUDE * levels, n_per)
    x = np.zeros(3)
    theta = np.empty(t.size)
    for k, uk in enumerate(AMPLITUDE * levels):
        sel = slice(k * n_per, (k + 1) * n_per)
        t_end = (k + 1) * HOLD
        sol = solve_ivp(_lugre_rhs, (k * HOLD, t_end), x, method="Radau", rtol=1e-9,
                        atol=[1e-12, 1e-10, 1e-12], t_eval=t[sel], args=(uk, p),
                        dense_output=True)
        theta[sel] = sol.y[0]
        x = sol.sol(t_end)
    if count is not None:
        theta = np.floor(theta / count + 0.5) * count
    return {"time": t, "input": u, "position": theta}


@pytest.fixture(scope="module")
def dynamic_fit():
    return DynamicFrictionFit(STATIC, J).fit(_presliding(FIT_LEVELS))


def test_dynamic_compare_on_a_validation_record(dynamic_fit):
    fit = dynamic_fit
    val = _presliding(VALIDATION_LEVELS)
    c = fit.compare(val)
    # the reference: the fitted parameters simulated by Radau from rest on the validation
    # input, then the sensor's offset and drift fitted by linear least squares (the
    # record's own, as in the fit's objective)
    p = fit.params_
    fitted = {k: float(getattr(p, k)) for k in TRUE}
    ref = _presliding(VALIDATION_LEVELS, fitted, count=None)["position"]
    y = val["position"]
    A = np.column_stack([np.ones(y.size), val["time"]])
    coef, *_ = np.linalg.lstsq(A, y - ref, rcond=None)
    r = y - ref - A @ coef
    rmse = math.sqrt(float(r @ r) / r.size)
    fit_percent = 100 * (1 - np.linalg.norm(r) / np.linalg.norm(y - y.mean()))
    assert c.n == y.size
    # the fit's substepped RK4 (h·ρ <= 0.3) against Radau at rtol 1e-9: the simulated
    # positions agree to ≈ 1e-4 of a count, far below the residual (≈ a third of a count),
    # so 1 % on the RMSE is ample and still fails for any other model or initial state
    assert c.rmse == pytest.approx(rmse, rel=0.01)
    assert c.fit_percent == pytest.approx(fit_percent, abs=0.01)
    # the fitted model predicts a record it has not seen: residuals within a few counts
    # (quantization alone is COUNT/sqrt(12) ≈ 0.29 counts) and the motion explained
    assert c.rmse < 3 * COUNT
    assert c.fit_percent > 95.0


def test_dynamic_compare_detects_a_wrong_model(dynamic_fit):
    # the same record from a bristle twice as stiff: the fitted model's prediction misses
    # by half the presliding displacement, which the metrics must show
    stiff = _presliding(VALIDATION_LEVELS, {**TRUE, "sigma0": 2 * TRUE["sigma0"]})
    good = dynamic_fit.compare(_presliding(VALIDATION_LEVELS))
    bad = dynamic_fit.compare(stiff)
    assert bad.rmse > 10 * good.rmse
    assert bad.fit_percent < good.fit_percent - 20


# --- drive (SI screw units) ----------------------------------------------------------------
DRIVE = {"inertia": 0.01, "viscous": 0.05, "coulomb": 0.2, "offset": 0.01}
FS = 1000.0  # Hz
DURATION = 10.0  # s
VISCOUS_CHANGE = 0.2  # relative change of the viscous coefficient in the validation record


def _drive(freqs, amps, viscous=DRIVE["viscous"]):
    """Analytic position θ = Σ A sin(2π f t) and the force of known drive parameters."""
    t = np.arange(int(DURATION * FS)) / FS
    w = 2 * np.pi * np.asarray(freqs)[:, None]
    a_ = np.asarray(amps)[:, None]
    theta = np.sum(a_ * np.sin(w * t), axis=0)
    v = np.sum(a_ * w * np.cos(w * t), axis=0)
    acc = np.sum(-a_ * w**2 * np.sin(w * t), axis=0)
    force = (DRIVE["inertia"] * acc + viscous * v + DRIVE["coulomb"] * np.sign(v)
             + DRIVE["offset"])
    return {"time": t, "position": theta, "force": force}, v


def test_drive_compare_on_a_second_record_against_the_closed_form():
    est = DriveFit(deadband=0.0, zoh_align=False)
    rec1, _ = _drive((0.5, 1.7), (1.0, 0.3))
    est.fit(rec1)
    for k in ("inertia", "viscous", "coulomb"):
        # noise-free: the filtered central differences are exact to (ωT)²/6 ≈ 1e-5 in the
        # pass band, and the reversals are smeared alike in torque and regressor; what is
        # left (≈ 2e-4 measured) comes from the reversals, 2e-3 leaves a margin
        assert est.params_[k] == pytest.approx(DRIVE[k], rel=2e-3), k
    # the offset is small beside the levels: the same error relative to the Coulomb level
    assert est.params_["offset"] == pytest.approx(DRIVE["offset"], abs=2e-3 * DRIVE["coulomb"])
    # second record: another trajectory, and a viscous coefficient 20 % higher; the
    # fitted model's force error is then Δb·v, whose closed form uses the analytic v
    rec2, v2 = _drive((0.3, 1.1), (1.5, 0.4), viscous=DRIVE["viscous"] * (1 + VISCOUS_CHANGE))
    c = est.compare(rec2)
    # samples the fit keeps: all but the filter's edge transients (2 cut-off periods at
    # each end), here compared over the whole record: 2 × 0.04 s of 10 s moves the RMS by
    # < 1 %, the decimation (every 2nd sample) not at all for these slow signals
    err = VISCOUS_CHANGE * DRIVE["viscous"] * v2
    rmse = math.sqrt(float(np.mean(err**2)))
    y = rec2["force"]
    spread = math.sqrt(float(np.mean((y - y.mean()) ** 2)))
    assert c.rmse == pytest.approx(rmse, rel=0.02)
    assert c.fit_percent == pytest.approx(100 * (1 - rmse / spread), rel=0.02)
    # the validation error of DriveFit.validate (relative to |y|) is the same residual
    rel = est.validate(rec2)
    assert rel == pytest.approx(100 * rmse / math.sqrt(float(np.mean(y**2))), rel=0.02)
    # and on a record of the fitted parameters themselves the error all but vanishes (what
    # is left is the smearing at the reversals, ≈ 5 % of the viscous change's error)
    rec3, _ = _drive((0.3, 1.1), (1.5, 0.4))
    assert est.compare(rec3).rmse < 0.1 * rmse


# --- units row through the CLI --------------------------------------------------------------
def _csv_with_units(path, header, units, columns):
    rows = [",".join(header), ",".join(units)]
    rows += [",".join(repr(float(x)) for x in row) for row in np.column_stack(columns)]
    path.write_text("\n".join(rows) + "\n", encoding="utf-8")
    return path


def test_drive_cli_carries_the_units_row_into_the_json_and_plot(tmp_path, capsys):
    # a linear drive logged in m and N: the fit is in those units, and says so
    rec, _ = _drive((0.5, 1.7), (0.1, 0.03))
    src = _csv_with_units(tmp_path / "lin.csv", ["t", "x", "F"], ["s", "m", "N"],
                          [rec["time"], rec["position"], rec["force"]])
    out, plot = tmp_path / "drive.json", tmp_path / "drive.svg"
    rc = main(["identify", "drive", str(src), "--time-col", "t", "--position-col", "x",
               "--force-col", "F", "--out", str(out), "--plot", str(plot), "--quiet"])
    assert rc == 0, capsys.readouterr().err
    units = json.loads(out.read_text())["units"]
    assert units == {"time": "s", "position": "m", "force": "N", "inertia": "kg",
                     "viscous": "N·s/m"}
    svg = plot.read_text()
    assert "force [N]" in svg and "N·m" not in svg


def test_dynamic_cli_carries_the_units_row_into_the_json_and_plot(tmp_path, capsys):
    # the presliding record of a linear stage logged in s, N and m (numbers as above)
    rec = _presliding(FIT_LEVELS)
    src = _csv_with_units(tmp_path / "pre.csv", ["t", "u", "x"], ["s", "N", "m"],
                          [rec["time"], rec["input"], rec["position"]])
    static = tmp_path / "static.json"
    static.write_text(json.dumps({"kind": "static-friction-fit", "smcdesign": "0.1.0",
                                  "params": STATIC.to_dict()}))
    out, plot = tmp_path / "dyn.json", tmp_path / "dyn.svg"
    rc = main(["identify", "dynamic", str(src), "--time-col", "t", "--input-col", "u",
               "--position-col", "x", "--static", str(static), "--inertia", str(J),
               "--out", str(out), "--plot", str(plot), "--quiet"])
    assert rc == 0, capsys.readouterr().err
    units = json.loads(out.read_text())["units"]
    assert units == {"time": "s", "input": "N", "position": "m", "velocity": "m/s",
                     "force": "N"}
    svg = plot.read_text()
    assert "position [m]" in svg and "input [N]" in svg and "rad" not in svg

