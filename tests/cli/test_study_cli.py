"""End-to-end: `smcdesign reproduce` and `smcdesign simulate` through the CLI."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from smcdesign.cli import main

EXPERIMENTS = (
    "vgsmc_sine_1um_2hz", "vgsmc_step_1um", "vgsmc_step_2p5um", "smc_sine_1um_2hz",
    "smc_step_1um", "smc_step_2p5um", "smc2x_sine_1um_2hz", "vgsmc_literal_sine_1um_2hz",
)
FIELDS = (
    "rms_error_nm", "max_error_nm", "steady_state_error_nm", "overshoot_pct", "u_min_V",
    "u_max_V", "chatter_tv_V_per_s", "K_mean_V", "K_max_V",
)


@pytest.fixture(scope="module")
def study(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("study")
    assert main(["reproduce", "--out", str(out), "--quick"]) == 0
    return out


def test_reproduce_writes_report_metrics_and_figures(study: Path) -> None:
    doc = json.loads((study / "metrics.json").read_text())
    for name in EXPERIMENTS:
        assert name in doc["experiments"], name
        for f in FIELDS:
            assert f in doc["experiments"][name], (name, f)
    report = (study / "report.md").read_text()
    assert "| claim | paper | measured here | reproduced |" in report
    figs = sorted(p.name for p in (study / "figures").glob("*.png"))
    assert "fig02_friction_map.png" in figs and "fig03_open_loop_100mV.png" in figs
    assert len(figs) >= 12  # Figs. 2-12 of the paper plus extras
    # every image referenced in the report exists
    for line in report.splitlines():
        if line.startswith("!["):
            path = line.rsplit("](", 1)[1].rstrip(")")
            assert (study / path).is_file(), path


def test_reproduce_physics_of_the_study(study: Path) -> None:
    doc = json.loads((study / "metrics.json").read_text())
    ex = doc["experiments"]
    # η and K from data (the default): the conventional K is the rule's K, 2K for smc2x
    # (a constant logged per sample: its mean is K to float rounding, rel 1e-12)
    K = doc["gains_from_data"]["K_V"]
    assert doc["extra"]["K_fixed_V"] == K
    assert ex["smc_sine_1um_2hz"]["K_mean_V"] == pytest.approx(K, rel=1e-12)
    assert ex["smc2x_sine_1um_2hz"]["K_mean_V"] == pytest.approx(2 * K, rel=1e-12)
    # the as-printed pairing winds K up far beyond the causal one (documented finding)
    assert ex["vgsmc_literal_sine_1um_2hz"]["K_max_V"] > 10 * ex["vgsmc_sine_1um_2hz"]["K_max_V"]
    # the causal gain stays bounded well inside the DAC range
    assert ex["vgsmc_sine_1um_2hz"]["K_max_V"] < 1.0
    # Fig. 2 calibration: positive breakaway near +0.4 V, negative threshold smaller
    fm = doc["extra"]["friction_map"]
    assert 0.3 < fm["positive_threshold_V"] < 0.5
    assert abs(fm["negative_threshold_V"]) < fm["positive_threshold_V"]
    # Fig. 3: 100 mV gives a sub-micrometre displacement
    assert 0.0 < doc["extra"]["open_loop_100mV"]["final_displacement_um"] < 1.0


def test_reproduce_claims_are_stated_with_a_verdict(study: Path) -> None:
    doc = json.loads((study / "metrics.json").read_text())
    from smcdesign.study.claims import CALIBRATION_TARGETS, CLAIMS

    assert len(doc["claims"]) == len(CLAIMS)  # only the paper's claims
    for c in doc["claims"]:
        assert c["reproduced"] in ("yes", "no")
        assert c["measured"]
    assert len(doc["calibration"]) == len(CALIBRATION_TARGETS)
    assert all(r["met"] in ("yes", "no") for r in doc["calibration"])
    assert any("winds the gain up" in r["finding"] for r in doc["beyond_the_paper"])
    report = (study / "report.md").read_text()
    for head in ("## Calibration targets", "## Beyond the paper: this project's findings",
                 "## Regime map"):
        assert head in report, head


def test_reproduce_eta_and_K_are_gains_from_data_on_the_saved_calibration_run(
        study: Path) -> None:
    from smcdesign.design.rules import gains_from_data

    doc = json.loads((study / "metrics.json").read_text())
    g = doc["gains_from_data"]
    assert doc["extra"]["eta_source"] == "data"
    data = np.genfromtxt(study / "calibration" / "vgsmc_calibration_sine.csv", delimiter=",",
                         names=True)
    t, v_cmd, u_m = data["t"], data["v_cmd"], data["u_m"]
    T = float(t[1] - t[0])
    delay = doc["extra"]["instruments"]["delay_samples"]
    # the causal pairing of the Kalman front end: u applied over the last sample,
    # v_cmd[k − 1 − delay], against u_m[k]; the rule skips g["skip_s"] of the record
    u, um = v_cmd[:-1 - delay], u_m[1 + delay:]
    start = int(round(g["skip_s"] / T)) - (1 + delay)
    ref = gains_from_data(u, um, eta_quantile=g["eta_quantile"], start=start)
    # the CSV keeps 12 significant digits of ~0.1 V values: 1e-12 V per sample, so 1e-9 V
    # is a wide margin on a quantile and a mean of them
    assert g["eta_V"] == pytest.approx(ref.eta, rel=0, abs=1e-9)
    assert g["K_V"] == pytest.approx(ref.K, rel=0, abs=1e-9)
    assert g["mean_abs_V"] == pytest.approx(ref.mean_abs, rel=0, abs=1e-9)
    assert g["p95_abs_V"] == pytest.approx(ref.p95_abs, rel=0, abs=1e-9)
    assert g["max_abs_V"] == pytest.approx(ref.max_abs, rel=0, abs=1e-9)
    # the experiments ran with that η: the variable gain never drops below it
    assert doc["extra"]["eta_V"] == g["eta_V"]
    assert doc["experiments"]["vgsmc_sine_1um_2hz"]["K_mean_V"] > g["eta_V"]
    report = (study / "report.md").read_text()
    assert "## η and K from measured data" in report
    assert f"{1e3 * g['eta_V']:.2f}" in report and f"{1e3 * g['K_V']:.2f}" in report


def test_reproduce_states_whether_each_fit_converged(study: Path) -> None:
    doc = json.loads((study / "metrics.json").read_text())
    ident = doc["extra"]["identification"]
    assert set(ident["convergence"]) == {"static", "drive", "dynamic"}
    # the dynamic fit stops on stagnation and reports it as converged
    assert ident["convergence"]["dynamic"]["success"] is True
    assert ident["success"] is True
    dyn = json.loads((study / "identification" / "dynamic_fit.json").read_text())
    assert dyn["success"] is True
    assert "Every fit converged" in (study / "report.md").read_text()


def test_reproduce_draws_one_figure_per_tracking_experiment(study: Path) -> None:
    doc = json.loads((study / "metrics.json").read_text())
    figs = {p.name for p in (study / "figures").glob("*.png")}
    for name in doc["experiments"]:
        assert f"{name}.png" in figs, name
    assert not any(n.endswith(("_tracking.png", "_voltage.png", "_gain.png")) for n in figs)


def test_reproduce_writes_the_regime_map(study: Path) -> None:
    doc = json.loads((study / "metrics.json").read_text())
    rm = doc["regime_map"]
    assert set(rm["controllers"]) == {"vgsmc", "smc", "smc2x", "vgsmc_bl", "smc_bl"}
    assert {"friction_scale", "inertia_ratio"} <= set(rm["sweeps"])
    for sw in rm["sweeps"].values():
        n = len(sw["levels"])
        for runs in sw["runs"].values():
            assert len(runs["rms_error_nm"]) == n
        # the paper's rule at every point: SMC's K is the mean of the VGSMC gain
        assert sw["runs"]["smc"]["K_mean_V"] == pytest.approx(sw["runs"]["vgsmc"]["K_mean_V"],
                                                              rel=1e-12)
    assert rm["realistic"] is not None
    assert len(rm["headline"]) == len(rm["sweeps"]) + 1
    assert (study / "figures" / "regime_map.png").is_file()
    # the fair chatter metrics are beside TV(u) for every experiment
    for d in doc["experiments"].values():
        assert "chatter_amplitude_V" in d and "chatter_vibration_nm" in d


def _write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


def test_simulate_writes_csv(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    cfg = _write(tmp_path / "run.toml", """
duration = 0.2
seed = 3
[controller]
kind = "vgsmc"
[reference]
kind = "sine"
amplitude = 1e-6
frequency_hz = 2.0
""")
    out = tmp_path / "run.csv"
    assert main(["simulate", "--config", str(cfg), "--out", str(out)]) == 0
    data = np.genfromtxt(out, delimiter=",", names=True)
    assert data.size == 1000  # 0.2 s at 5 kHz
    assert {"t", "v_cmd", "K", "y", "r"} <= set(data.dtype.names)
    info = json.loads(capsys.readouterr().out)
    assert info["samples"] == 1000


@pytest.mark.parametrize(
    "text, needle",
    [
        ("duration = 0.1\n[controller]\nkind = 'bogus'\n[reference]\nkind='step'\namplitude=1e-6\n",
         "[controller] kind"),
        ("duration = 0.1\n[controller]\nkind = 'vgsmc'\nlam = -1.0\n"
         "[reference]\nkind='step'\namplitude=1e-6\n", "lam"),
        ("duration = 0.1\n[controller]\nkind = 'vgsmc'\nlamda = 150.0\n", "lamda"),
        ("duration = 0.1\n[reference]\nkind = 'sine'\namplitude = 1e-6\nfreq = 2.0\n",
         "[reference]"),
        ("duration = 0.1\nbogus = 1\n", "unknown key"),
        ("duration = [\n", "invalid TOML"),
    ],
)
def test_simulate_bad_config_one_line_exit_2_no_output(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], text: str, needle: str
) -> None:
    cfg = _write(tmp_path / "bad.toml", text)
    out = tmp_path / "run.csv"
    assert main(["simulate", "--config", str(cfg), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and needle in err, err
    assert not out.exists()


def test_ideal_step_overshoot_explains_the_step_claim() -> None:
    """Eq. (5) with its integral term: no overshoot at K = 0 (eq. 18 holds from the start,
    e = e0(1 + λt)e^{-λt} is monotone), but a reaching phase (K > 0) builds up ∫e that the
    sliding motion must unwind, so the same perfect, frictionless plant overshoots."""
    from smcdesign.rig import Testbed
    from smcdesign.study.run import ideal_step_overshoot

    tb = Testbed.load()
    # 0.5 %: the sampled loop (λT = 0.03) adds at most a fraction of a percent to the
    # monotone continuous response; quantization and noise are off
    assert ideal_step_overshoot(tb, 0.0) < 0.5
    # 5 %: far below the 20-40 % measured for K in the study's range, far above numerics
    assert ideal_step_overshoot(tb, 0.035) > 5.0


def test_reproduce_uses_identified_values(study: Path) -> None:
    doc = json.loads((study / "metrics.json").read_text())
    assert doc["extra"]["nominal_source"] == "identified"
    cm = doc["extra"]["controller_model"]
    # identified values, not the truth and not the config's hand estimate (6.728e-5)
    assert cm["j_hat"] != cm["j_true"]
    assert abs(cm["j_hat"] - cm["j_true"]) / cm["j_true"] < 0.02  # issue-4 inertia tolerance
    assert cm["friction_hat"]["fc_neg"] != cm["friction_true"]["fc_neg"]
    for name in ("static", "drive", "dynamic"):
        assert (study / "identification" / f"{name}_fit.json").is_file()
