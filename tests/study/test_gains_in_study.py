"""η and the baseline's K from measured data in the study (issue #10, item 3), and the
identification's convergence report.

The references are computed here from the logged signals, not from the study's own helper:
|u − u_m| is rebuilt from the command and the model command with the Kalman front end's
causal pairing (u applied over the last sample, i.e. v_cmd[k − 1 − delay], against
u_m[k]), and passed to :func:`smcdesign.design.rules.gains_from_data`.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from smcdesign.design.rules import gains_from_data
from smcdesign.rig import testbed as rig_testbed
from smcdesign.sim.references import Sine
from smcdesign.study.run import CALIBRATION_SKIP, ETA_QUANTILE, calibrate_gains


@pytest.fixture(scope="module")
def tb() -> rig_testbed.Testbed:
    return rig_testbed.Testbed.load()


def paired_model_error(v_cmd: np.ndarray, u_m: np.ndarray, delay: int
                       ) -> tuple[np.ndarray, np.ndarray]:
    """(u, u_m) pairs as the causal VGSMC with the Kalman front end forms them [V]."""
    return v_cmd[:-1 - delay], u_m[1 + delay:]


def test_calibration_gains_are_gains_from_data_on_the_logged_signals(
        tb: rig_testbed.Testbed) -> None:
    run = tb.run(tb.smc(gain="variable", pairing="causal"), Sine(1e-6, 2.0), 0.3)
    s = run.signals
    d = tb.instruments.delay
    u, um = paired_model_error(np.asarray(s["v_cmd"]), np.asarray(s["u_m"]), d)
    # the pairing rebuilt here is the controller's: K = |u − u_m| + η sample by sample
    # (float64 rounding of a difference of ~0.1 V numbers: 1e-15 V; 1e-12 V is margin)
    np.testing.assert_allclose(np.abs(u - um) + tb.design.eta, s["K"][1 + d:], rtol=0,
                               atol=1e-12)
    start = int(round(CALIBRATION_SKIP / tb.T)) - (1 + d)  # the pairs start 1 + d later
    ref = gains_from_data(u, um, eta_quantile=ETA_QUANTILE, start=start)
    got = calibrate_gains(tb, run)
    # same samples, same rule: equal up to rounding of the quantile (1e-12 V)
    assert got["eta_V"] == pytest.approx(ref.eta, rel=0, abs=1e-12)
    assert got["K_V"] == pytest.approx(ref.K, rel=0, abs=1e-12)
    assert got["p95_abs_V"] == pytest.approx(ref.p95_abs, rel=0, abs=1e-12)
    assert got["max_abs_V"] == pytest.approx(ref.max_abs, rel=0, abs=1e-12)
    assert got["eta_config_V"] == tb.design.eta
    # the rule's meaning: the one-sample-old gain covers the next |d| at ~q of the samples
    assert got["coverage"] == pytest.approx(ETA_QUANTILE, abs=0.01)  # quantile granularity


def test_run_study_refuses_an_unknown_eta_source(tmp_path) -> None:
    from smcdesign.study import run_study

    with pytest.raises(ValueError, match="eta"):
        run_study(tmp_path, eta="hand")


def test_reproduce_eta_option_is_parsed() -> None:
    from smcdesign.cli import build_parser

    assert build_parser().parse_args(["reproduce", "--out", "x"]).eta == "data"
    assert build_parser().parse_args(["reproduce", "--out", "x", "--eta", "config"]).eta == \
        "config"
    with pytest.raises(SystemExit):
        build_parser().parse_args(["reproduce", "--out", "x", "--eta", "0.01"])


def test_a_fit_that_does_not_converge_is_reported_not_passed(tb: rig_testbed.Testbed) -> None:
    from smcdesign.rig.identify import identify_rig

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        # one IPOPT iteration cannot meet the dynamic fit's convergence test
        m = identify_rig(tb.true_plant(), tb.T, tb.instruments, speeds=(0.005, 1.5),
                         n_speeds=10, seed=11, force_noise_std=2e-3, presliding_hold=0.05,
                         presliding_ramp=0.3, dynamic_options={"max_iter": 1})
    assert m.convergence["dynamic"]["success"] is False
    assert m.success is False
    assert m.convergence["static"]["success"] is True
    assert any("dynamic fit did not converge" in str(w.message) for w in caught)
    assert any("dynamic fit did not converge" in w for w in m.warnings)
    doc = m.to_dict()
    assert doc["success"] is False and doc["convergence"]["dynamic"]["success"] is False
