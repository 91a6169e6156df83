"""Issue #11 failures of the static map fit, on data made here with that property.

* friction that rises from rest (Fs < Fc, a worm drive / robot joint): the right estimate,
  reported as ``"stribeck": "rising"``;
* five near-zero-velocity samples carrying a stiction-like torque: excluded and said (or
  refused), never a spike fitted to them;
* a peak the data do not support, or a parameter on its bound: a one-line refusal, exit 2,
  no file; written with ``--force`` and flagged in the JSON.

The data are generated from known parameters with an independent closed form
(``Fc + (Fs − Fc) exp(−(v/vs)²) + σ2 v``, written out here, not smcdesign's map).
"""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest

from smcdesign.cli import main
from smcdesign.errors import FitError
from smcdesign.identification import StaticFrictionFit

# a worm drive's friction rising from rest [N·m, rad/s]
RISING = {"fc": 0.50, "fs": 0.30, "vs": 0.05, "sigma2": 0.20}
FALLING = {"fc": 0.50, "fs": 0.65, "vs": 0.02, "sigma2": 0.10}
NOISE = 2e-3  # N·m rms torque noise (0.4 % of Fc)
# Tolerances: with 2e-3 N·m noise on 60 points the Jacobian standard errors are about
# 1e-3 N·m (levels) and 5 % (vs); 3 % on the levels and 20 % on vs are several sigma.
TOL = {"fc": 0.03, "fs": 0.03, "vs": 0.20, "sigma2": 0.08}


def _map(p: dict[str, float], v: np.ndarray) -> np.ndarray:
    a = np.abs(v)
    return np.sign(v) * (p["fc"] + (p["fs"] - p["fc"]) * np.exp(-(a / p["vs"]) ** 2)
                         + p["sigma2"] * a)


def _data(p: dict[str, float], seed: int = 0, n: int = 30, lo: float = 2e-3,
          hi: float = 2.0) -> tuple[np.ndarray, np.ndarray]:
    a = np.geomspace(lo, hi, n)
    v = np.concatenate([-a, a])
    f = _map(p, v) + np.random.default_rng(seed).normal(0.0, NOISE, v.size)
    return v, f


def _csv(path, v, f):
    np.savetxt(path, np.column_stack([v, f]), delimiter=",", header="v,f", comments="")
    return path


def _cli(tmp_path, data, *extra):
    out = tmp_path / "fit.json"
    rc = main(["identify", "static", str(data), "--velocity-col", "v", "--force-col", "f",
               "--out", str(out), "--quiet", *extra])
    return rc, out


def _check(got: dict[str, float], truth: dict[str, float]) -> None:
    for k, tol in TOL.items():
        assert abs(got[k] - truth[k]) / truth[k] < tol, (k, got[k], truth[k])


def test_rising_map_is_estimated_and_reported_as_rising(tmp_path):
    v, f = _data(RISING)
    rc, out = _cli(tmp_path, _csv(tmp_path / "worm.csv", v, f))
    assert rc == 0
    d = json.loads(out.read_text())
    assert d["stribeck"] == "rising"
    _check(d["params"], RISING)
    assert d["fit"]["support"]["map"]["stribeck"] == "rising"


def test_rising_map_refused_when_only_a_falling_term_is_allowed(tmp_path, capsys):
    # the former model (Fs >= Fc) can only put Fs on Fc: a parameter on its bound
    v, f = _data(RISING)
    rc, out = _cli(tmp_path, _csv(tmp_path / "worm.csv", v, f), "--stribeck", "falling")
    err = capsys.readouterr().err.strip()
    assert rc == 2 and not out.exists()
    assert len(err.splitlines()) == 1 and "refused" in err and "bound" in err


def test_asymmetric_falling_and_rising_sides():
    v, f = _data(FALLING)
    vr, fr = _data(RISING, seed=1)
    vv = np.concatenate([v[v > 0], vr[vr < 0]])
    ff = np.concatenate([f[v > 0], fr[vr < 0]])
    fit = StaticFrictionFit(asymmetric=True).fit({"velocity": vv, "force": ff})
    p = fit.params_
    assert p.shape() == "falling" and p.shape(negative=True) == "rising"
    _check({"fc": p.fc, "fs": p.fs, "vs": p.vs, "sigma2": p.sigma2}, FALLING)
    neg = p.side(True)
    _check(dict(zip(("fc", "fs", "vs", "sigma2"), neg, strict=True)), RISING)
    d = fit.result_.to_dict()
    assert d["stribeck"] == "falling" and d["stribeck_negative"] == "rising"


def _with_near_zero_outliers():
    # the map measured down to 1e-3 rad/s, plus 5 samples at 1e-7 … 5e-7 rad/s (a velocity
    # estimate at its noise floor) carrying 0.66 … 0.70 N·m: the torque never exceeds 0.7
    v, f = _data(FALLING, lo=1e-3)
    near = np.array([1e-7, 2e-7, 3e-7, 4e-7, 5e-7])
    tq = np.array([0.66, 0.70, 0.68, 0.69, 0.67])
    return np.concatenate([v, near]), np.concatenate([f, tq])


def test_near_zero_outliers_are_excluded_and_said(tmp_path, capsys):
    v, f = _with_near_zero_outliers()
    rc, out = _cli(tmp_path, _csv(tmp_path / "joint.csv", v, f), "--asymmetric")
    assert rc == 0
    d = json.loads(out.read_text())
    _check(d["params"], FALLING)
    _check(d["params_negative"], FALLING)
    sup = d["fit"]["support"]
    assert sup["excluded"] == 5 and "positive: 5 point(s)" in sup["excluded_why"][0]
    assert d["fit"]["n"] == v.size - 5


def test_near_zero_outliers_excluded_by_the_velocity_resolution():
    # 5 slow samples at 2e-5 … 6e-5 rad/s, not cut off by a wide gap (1.2 decades below
    # the map's 1e-3): the resolution 1e-5 rad/s excludes them (below 10 resolutions)
    v, f = _data(FALLING, lo=1e-3)
    v = np.concatenate([v, np.array([2e-5, 3e-5, 4e-5, 5e-5, 6e-5])])
    f = np.concatenate([f, np.array([0.66, 0.70, 0.68, 0.69, 0.67])])
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        fit = StaticFrictionFit(velocity_resolution=1e-5).fit({"velocity": v, "force": f})
    assert any("velocity resolution" in str(w.message) for w in rec)
    p = fit.params_
    _check({"fc": p.fc, "fs": p.fs, "vs": p.vs, "sigma2": p.sigma2}, FALLING)
    assert fit.result_.support["excluded"] == 5


def test_spike_on_a_handful_of_slow_samples_is_refused_one_line_no_file(tmp_path, capsys):
    # speeds 0.1 … 2 rad/s plus 5 slow points at 0.01 rad/s only (one distinct speed): a
    # Stribeck peak there rests on one speed and is refused, not written
    v, f = _data(FALLING, lo=0.1, n=20)
    slow = np.full(5, 0.01)
    tq = 0.69 + np.random.default_rng(3).normal(0.0, NOISE, 5)
    v = np.concatenate([v, slow])
    f = np.concatenate([f, tq])
    rc, out = _cli(tmp_path, _csv(tmp_path / "spike.csv", v, f), "--asymmetric")
    err = capsys.readouterr().err.strip()
    assert rc == 2 and not out.exists()
    assert len(err.splitlines()) == 1
    assert "positive side: stiction peak not supported by the data" in err
    # forced: written, with the reason in the JSON
    rc, out = _cli(tmp_path, tmp_path / "spike.csv", "--asymmetric", "--force")
    assert rc == 0
    d = json.loads(out.read_text())
    assert any("stiction peak not supported" in r for r in d["forced"])
    assert d["fit"]["support"]["positive"]["vs_edge"] == "low"


def test_sigma2_on_its_bound_is_refused_and_flagged_when_forced(tmp_path, capsys):
    p = dict(FALLING, sigma2=0.0)
    v, f = _data(p, n=20)
    f = f - 0.05 * np.sign(v) * np.abs(v) / 2.0  # a friction that falls at speed: σ2 -> 0
    data = _csv(tmp_path / "flat.csv", v, f)
    rc, out = _cli(tmp_path, data)
    err = capsys.readouterr().err.strip()
    assert rc == 2 and not out.exists() and "sigma2 = " in err and "bound 0" in err
    rc, out = _cli(tmp_path, data, "--force")
    assert rc == 0 and any("sigma2" in r for r in json.loads(out.read_text())["forced"])


def test_delta_free_and_fixed_from_the_cli(tmp_path):
    a = np.geomspace(2e-3, 2.0, 30)
    v = np.concatenate([-a, a])
    rng = np.random.default_rng(5)
    f = np.sign(v) * (0.5 + 0.15 * np.exp(-((np.abs(v) / 0.02) ** 1.2)) + 0.1 * np.abs(v))
    f = f + rng.normal(0.0, 5e-4, v.size)
    data = _csv(tmp_path / "d.csv", v, f)
    rc, out = _cli(tmp_path, data, "--delta", "free")
    assert rc == 0
    d = json.loads(out.read_text())
    # 5e-4 N·m noise on 60 points determines δ to a few %; 15 % leaves margin
    assert d["params"]["delta"] == pytest.approx(1.2, rel=0.15)
    assert d["fit"]["support"]["delta"] == "free"
    rc, out = _cli(tmp_path, data, "--delta", "1.2")
    assert rc == 0
    d = json.loads(out.read_text())
    assert d["params"]["delta"] == 1.2 and d["fit"]["support"]["delta"] == "fixed"


def test_library_refusal_is_a_fit_error_naming_the_side():
    v, f = _data(RISING)
    with pytest.raises(FitError, match=r"^static fit refused: map: .* bound"):
        StaticFrictionFit(stribeck="falling").fit({"velocity": v, "force": f})
