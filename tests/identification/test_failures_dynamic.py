"""Issue #11 failures of the dynamic (σ0, σ1) fit, on presliding data made here.

The records are generated from known LuGre parameters by an independent reference: the
LuGre mass model written out below and integrated by scipy ``solve_ivp`` (Radau, rtol 1e-9)
over each interval of constant (ZOH) torque — not smcdesign's model or integrator. Then:

* the same record with a 1 mm (1e-3 rad) encoder offset → the right estimate;
* a motion of 0.3 encoder counts → a one-line refusal with the numbers, exit 2, no file;
* a gap in the sampling → refused clearly; a jittered (irregular) sampling → handled;
* a time budget too small → a clear non-convergence message, nothing written.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from smcdesign.cli import main
from smcdesign.errors import DataError, FitError
from smcdesign.identification import DynamicFrictionFit, StaticFrictionParams

# plant and friction in screw units [kg·m², N·m/rad, N·m·s/rad, N·m, rad/s]
J = 1e-4
TRUE = {"sigma0": 30.0, "sigma1": 0.1, "sigma2": 0.004, "fc": 0.03, "fs": 0.04, "vs": 0.02}
STATIC = StaticFrictionParams(fc=TRUE["fc"], fs=TRUE["fs"], vs=TRUE["vs"],
                              sigma2=TRUE["sigma2"])
T = 1e-3  # 1 kHz
HOLD = 0.2  # s per torque level
LEVELS = np.array([0.0, 0.5, 1.0, 0.5, 0.0, -0.5, -1.0, -0.5, 0.0, 0.5])
AMPLITUDE = 0.02  # N·m, half the breakaway
COUNT = 1e-5  # rad per encoder count: the presliding range 6.7e-4 rad is ≈ 67 counts
# Tolerances of the issue ("Identification from measured data"): σ0 within 10 %, σ1 within
# 30 % (the step responses are short and quantized).
TOL_S0, TOL_S1 = 0.10, 0.30


def _lugre_rhs(_t, x, u):
    v, z = x[1], x[2]
    g = TRUE["fc"] + (TRUE["fs"] - TRUE["fc"]) * math.exp(-((v / TRUE["vs"]) ** 2))
    dz = v - TRUE["sigma0"] * abs(v) * z / g
    f = TRUE["sigma0"] * z + TRUE["sigma1"] * dz + TRUE["sigma2"] * v
    return [v, (u - f) / J, dz]


def _record(times: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """Exact (Radau) positions at ``times`` under the ZOH torque steps (no quantization)."""
    n_per = int(round(HOLD / T))
    u_levels = AMPLITUDE * LEVELS
    t = np.arange(LEVELS.size * n_per) * T if times is None else times
    u = u_levels[np.minimum((t / HOLD).astype(int), LEVELS.size - 1)]
    x = np.zeros(3)
    theta = np.empty(t.size)
    for k, uk in enumerate(u_levels):
        sel = (t >= k * HOLD) & (t < (k + 1) * HOLD) if k < LEVELS.size - 1 else t >= k * HOLD
        t_end = t[sel][-1] if k == LEVELS.size - 1 else (k + 1) * HOLD
        sol = solve_ivp(_lugre_rhs, (k * HOLD, t_end), x, method="Radau", rtol=1e-9,
                        atol=[1e-12, 1e-10, 1e-12], t_eval=t[sel], args=(uk,),
                        dense_output=True)
        theta[sel] = sol.y[0]
        x = sol.sol(t_end)
    return {"time": t, "input": u, "position": theta}


@pytest.fixture(scope="module")
def clean():
    return _record()


def _quantized(rec, count=COUNT, offset=0.0, phase=0.5):
    pos = (np.floor(rec["position"] / count + phase) * count) + offset
    return {"time": rec["time"], "input": rec["input"], "position": pos}


def _check(fit) -> None:
    p = fit.params_
    assert abs(p.sigma0 - TRUE["sigma0"]) / TRUE["sigma0"] < TOL_S0, p.sigma0
    assert abs(p.sigma1 - TRUE["sigma1"]) / TRUE["sigma1"] < TOL_S1, p.sigma1


def test_one_millimetre_encoder_offset_gives_the_right_estimate(clean):
    # formerly IPOPT stopped with Invalid_Number_Detected beyond ≈ 100 µm of offset
    base = DynamicFrictionFit(STATIC, J).fit(_quantized(clean))
    fit = DynamicFrictionFit(STATIC, J).fit(_quantized(clean, offset=1234.57e-6))
    _check(base)
    _check(fit)
    assert fit.result_.success
    # the offset only shifts the record: same estimate to the solver's tolerance (1e-4)
    assert fit.params_.sigma0 == pytest.approx(base.params_.sigma0, rel=1e-4)
    assert fit.result_.offset == pytest.approx(1234.57e-6, abs=COUNT)
    # and the same fit quality (the residuals are those of the record without offset)
    assert fit.result_.rmse == pytest.approx(base.result_.rmse, rel=1e-3)


def test_linear_drift_is_estimated(clean):
    rate = 2e-5  # rad/s of sensor drift: 0.04 counts per level hold, 3.6e-5 rad over 1.8 s
    rec = _quantized(clean)
    rec["position"] = rec["position"] + rate * rec["time"]
    fit = DynamicFrictionFit(STATIC, J).fit(rec)
    _check(fit)
    # one count over the 2 s record resolves the rate to ≈ 5e-6 rad/s
    assert fit.result_.drift == pytest.approx(rate, abs=5e-6)


def _csv(path, rec):
    np.savetxt(path, np.column_stack([rec["time"], rec["input"], rec["position"]]),
               delimiter=",", header="t,u,x", comments="")
    return path


def _static_json(path):
    path.write_text(json.dumps({"kind": "static-friction-fit", "smcdesign": "0.1.0",
                                "params": STATIC.to_dict()}))
    return path


def test_motion_of_a_third_of_a_count_is_refused_in_one_line(clean, tmp_path, capsys):
    ptp = float(np.ptp(clean["position"]))
    count = ptp / 0.3
    rec = _quantized(clean, count=count, phase=0.85)  # crosses one count boundary
    data = _csv(tmp_path / "pre.csv", rec)
    out = tmp_path / "dyn.json"
    rc = main(["identify", "dynamic", str(data), "--time-col", "t", "--input-col", "u",
               "--position-col", "x", "--static", str(_static_json(tmp_path / "s.json")),
               "--inertia", str(J), "--out", str(out), "--quiet"])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and not out.exists()
    assert len(err.splitlines()) == 1
    assert "moves by 1 count(s)" in err and "cannot determine sigma0" in err
    # with the true resolution given, the measured range is still one count: refused
    with pytest.raises(FitError, match="fewer than min_counts=3"):
        DynamicFrictionFit(STATIC, J, position_resolution=count).fit(rec)


def test_gap_in_the_sampling_is_refused_and_jitter_is_handled(clean):
    rec = _quantized(clean)
    t = rec["time"].copy()
    t[900:] += 0.05  # a 50 ms gap (50 samples) in the record
    with pytest.raises(DataError, match=r"gap in the sampling at row 901"):
        DynamicFrictionFit(STATIC, J).fit({**rec, "time": t})
    # ±20 % jitter of the sample instants: the input is held over each actual step
    rng = np.random.default_rng(0)
    tj = np.arange(clean["time"].size) * T + rng.uniform(-0.2, 0.2, clean["time"].size) * T
    tj[0] = 0.0
    jit = _quantized(_record(tj))
    fit = DynamicFrictionFit(STATIC, J).fit(jit)
    _check(fit)


def test_time_budget_gives_a_clear_message_and_no_file(clean, tmp_path, capsys):
    fit = DynamicFrictionFit(STATIC, J, time_budget=1e-3)
    with pytest.warns(Warning, match="time budget"):
        fit.fit(_quantized(clean))
    assert not fit.result_.success and "time budget of 0.001 s" in fit.result_.message
    data = _csv(tmp_path / "pre.csv", _quantized(clean))
    out = tmp_path / "dyn.json"
    rc = main(["identify", "dynamic", str(data), "--time-col", "t", "--input-col", "u",
               "--position-col", "x", "--static", str(_static_json(tmp_path / "s.json")),
               "--inertia", str(J), "--time-budget", "0.001", "--out", str(out), "--quiet"])
    err = capsys.readouterr().err.strip()
    assert rc == 3 and not out.exists() and len(err.splitlines()) == 1
    assert "time budget" in err
