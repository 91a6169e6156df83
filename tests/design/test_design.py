"""Robust design (smcdesign.design): gain bound, λ/η/φ rules, LMI certificate, study config."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest

from smcdesign.analysis import discrete_loop
from smcdesign.design import (
    DEFAULT_STUDY,
    GridConfig,
    UncertaintySet,
    choose_eta,
    choose_lambda,
    design_point,
    gain_table,
    load_study,
    parameter_hash,
    robust_certificate,
    switching_gain_bound,
    with_inertia,
)
from smcdesign.errors import ConfigError
from smcdesign.friction import LuGre, LuGreParams
from smcdesign.plants import BallScrewParams, two_mass_model
from smcdesign.sim.references import Sine

NOMINAL = LuGreParams(sigma0=25.0, sigma1=0.03, sigma2=0.004, fc=0.025, fs=0.033, vs=0.02)


@pytest.fixture(scope="module")
def study():
    return load_study()


@pytest.fixture(scope="module")
def point(study):
    return design_point(study)


# ---------------------------------------------------------------------------------------
# configuration
# ---------------------------------------------------------------------------------------
LEGACY_STUDY = Path(__file__).resolve().parents[1] / "data" / "legacy_study.toml"


def test_default_study_matches_the_testbed_numbers(study, testbed_raw):
    """One configuration: the study's true plant is the rig of `reproduce` (J_rot 8 % above
    Table 1), its nominal plant what the controller is told (Table 1's J)."""
    assert study.source == str(DEFAULT_STUDY)
    # the bundled rig's law is LuGre outside the fitted δ = 2 family (δ = 1, vs doubled to keep
    # the Fig. 2 stick calibration); its other numbers are the testbed's
    assert study.friction_true == LuGreParams(**dict(testbed_raw, vs=0.04, delta=1.0))
    # [rig.effects] of the bundled rig put a 0.5 kg payload the nominal does not know on the slide
    assert study.plant_true.mech == dataclasses.replace(BallScrewParams(), j_rot=6.4e-5,
                                                       m2=11.79 + 0.5)
    assert study.plant_nominal.rigid_inertia == pytest.approx(6.728e-5, rel=1e-15)
    assert study.mech == study.plant_nominal.mech
    assert study.T == 2e-4
    assert study.instruments.delay == 1
    assert study.grid.payload_kg == (0.0, 5.0)
    h = study.parameter_hash()
    assert len(h) == 64 and int(h, 16) >= 0
    assert study.to_dict()["uncertainty"]["inertia_factor"] == [0.9, 1.2]


def test_parameter_hash_follows_the_physics(tmp_path, study):
    """The hash changes with a rig parameter and not with a comment or a grid setting."""
    base = DEFAULT_STUDY.read_text(encoding="utf-8")
    same = tmp_path / "same.toml"
    same.write_text("# a comment\n" + base.replace("t_final = 0.4", "t_final = 0.3"),
                    encoding="utf-8")
    assert load_study(same).parameter_hash() == study.parameter_hash()
    other = tmp_path / "other.toml"
    other.write_text(base.replace("sigma0 = 30.0", "sigma0 = 31.0"), encoding="utf-8")
    assert load_study(other).parameter_hash() != study.parameter_hash()
    # the former helper still fingerprints parameter objects
    h = parameter_hash(study.mech, study.friction_true, study.friction_nominal)
    assert h != parameter_hash(study.mech, dataclasses.replace(study.friction_true, sigma0=31.0),
                               study.friction_nominal)


def test_former_study_file_still_loads(study, testbed_raw):
    """tests/data/legacy_study.toml is the former bundled study.toml: it is translated into the
    one schema (same Table 1 plant for truth and design, seed 0)."""
    old = load_study(LEGACY_STUDY)
    assert old.plant_true.mech == BallScrewParams()
    # the former file's law is the δ = 2 LuGre of the testbed numbers (no rig effects)
    assert old.friction_true == LuGreParams(**testbed_raw)
    assert old.friction_nominal == study.friction_nominal
    assert old.instruments.seed == 0
    assert old.design == study.design and old.grid == study.grid


def _write(tmp_path, text, name="s.toml"):
    base = LEGACY_STUDY.read_text(encoding="utf-8")
    p = tmp_path / name
    p.write_text(base + "\n" + text, encoding="utf-8")
    return p


def _replace(tmp_path, old, new):
    base = LEGACY_STUDY.read_text(encoding="utf-8")
    assert old in base
    p = tmp_path / "s.toml"
    p.write_text(base.replace(old, new), encoding="utf-8")
    return p


@pytest.mark.parametrize(
    "old,new,match",
    [
        ("k_flex = 5.0", "k_flxe = 5.0", r"\[design\] unknown key\(s\): k_flxe"),
        ("noise_std = 0.5e-9", "noise_std = -1.0", r"\[rig.instruments\] noise_std.*"
         r"former study schema.*\[instruments\] -> \[rig.instruments\]"),
        ("inertia_factor = [0.9, 1.2]", "inertia_factor = [1.2, 0.9]",
         r"\[uncertainty\] inertia_factor"),
        ("sigma0 = 30.0", 'sigma0 = "stiff"', r"\[rig.friction\] sigma0.*"
         r"\[friction.true\] -> \[rig.friction\]"),
        ("t_start = 0.1", "t_start = 5.0", r"\[grid\] t_start"),
        ('gain = "variable"', 'gain = "adaptive"', r"\[controller\] gain"),
        ("payload_kg = [0.0, 5.0]", "payload_kg = [5.0, 0.0]", r"\[grid\] payload_kg"),
        ("fc = [0.02, 0.035]", "fcc = [0.02, 0.035]", r"\[uncertainty\] unknown key"),
    ],
)
def test_bad_config_names_table_and_key(tmp_path, old, new, match):
    with pytest.raises(ConfigError, match=match):
        load_study(_replace(tmp_path, old, new))


def test_unknown_table_and_invalid_toml(tmp_path):
    with pytest.raises(ConfigError, match="unknown table"):
        load_study(_write(tmp_path, "[extras]\nx = 1\n"))
    p = tmp_path / "broken.toml"
    p.write_text("[study\nname=1", encoding="utf-8")
    with pytest.raises(ConfigError, match="invalid TOML"):
        load_study(p)


# ---------------------------------------------------------------------------------------
# switching gain
# ---------------------------------------------------------------------------------------
def test_gain_bound_for_a_coulomb_level_error_is_closed_form():
    mech = BallScrewParams()
    unc = UncertaintySet(friction={"fc": (0.02, 0.03)})
    ref = Sine(5e-6, 2.0)
    b = switching_gain_bound(mech.inertia, NOMINAL, unc, [ref], lead=mech.lead, k_u=0.1,
                             eta=0.01, t_final=0.5)
    vmax = 5e-6 * 2 * math.pi * 2.0 / mech.lead  # θ̇d at t = 0
    # F̃ = (fc − f̂c)(1 − e^{−(v/vs)²}) (σ2 and fs exact); largest at the largest |v|
    expect = 0.005 * (1 - math.exp(-((vmax / NOMINAL.vs) ** 2)))
    assert b.delta_max == pytest.approx(expect, rel=1e-12)
    assert b.K == pytest.approx((expect + 0.01 * 0.1) / 0.1, rel=1e-12)
    assert b.inertia_part == 0.0
    assert b.n_vertices == 2


def test_gain_bound_for_inertia_error_is_closed_form():
    mech = BallScrewParams()
    unc = UncertaintySet(inertia_factor=(0.8, 1.3))
    A, f = 1e-6, 1.0
    b = switching_gain_bound(mech.inertia, NOMINAL, unc, [Sine(A, f)], lead=mech.lead,
                             k_u=0.1, eta=0.0, t_final=1.0)
    # |J̃ θ̈d| ≤ 0.3 Ĵ A ω²/l_p, attained at t = 1/(4f) (a sample of the 5 kHz grid)
    expect = 0.3 * mech.inertia * A * (2 * math.pi * f) ** 2 / mech.lead
    assert b.delta_max == pytest.approx(expect, rel=1e-10)
    assert b.worst["J_factor"] == 1.3
    assert b.friction_part == 0.0


def test_gain_bound_dominates_random_plants_in_the_box(study):
    """Independent check with LuGre.steady_state at random points inside the box."""
    mech = study.mech
    jh = mech.inertia
    refs = [Sine(1e-6, 2.0), Sine(5e-6, 1.0)]
    unc = study.uncertainty
    b = switching_gain_bound(jh, study.friction_nominal, unc, refs, lead=mech.lead,
                             k_u=mech.k_u, eta=0.01, t_final=1.0)
    t = np.arange(0.0, 1.0 + 1e-4, 2e-4)
    vel = [ref.evaluate(t)[1] / mech.lead for ref in refs]
    acc = [ref.evaluate(t)[2] / mech.lead for ref in refs]
    f_hat = [LuGre(study.friction_nominal).steady_state(v) for v in vel]
    rng = np.random.default_rng(0)
    worst = 0.0
    names = ("fc", "fs", "vs", "sigma2", "fc_neg", "fs_neg")
    for _ in range(150):
        vals = {k: rng.uniform(*unc.friction[k]) for k in names}
        if vals["fs"] < vals["fc"] or vals["fs_neg"] < vals["fc_neg"]:
            continue
        p = dataclasses.replace(study.friction_nominal, **vals)
        jf = rng.uniform(*unc.inertia_factor)
        for v, a, fh in zip(vel, acc, f_hat, strict=True):
            d = np.abs((jf - 1) * jh * a + LuGre(p).steady_state(v) - fh)
            worst = max(worst, float(np.max(d)))
    assert 0 < worst <= b.delta_max * (1 + 1e-12)
    # the reported worst vertex attains the bound (independent evaluation)
    w = b.worst
    pw = LuGreParams(sigma0=25.0, sigma1=0.03, sigma2=w["sigma2"], fc=w["fc"],
                     fs=w["fs"], vs=w["vs"], fc_neg=w["fc_neg"], fs_neg=w["fs_neg"],
                     vs_neg=w["vs_neg"], sigma2_neg=w["sigma2_neg"])
    i = int(w["reference_index"])
    k = int(round(w["t_s"] / 2e-4))
    d = ((w["J_factor"] - 1) * jh * acc[i][k] + LuGre(pw).steady_state(vel[i][k:k + 1])[0]
         - f_hat[i][k])
    assert abs(d) == pytest.approx(b.delta_max, rel=1e-12)


def test_lambda_rule(two_mass):
    ch = choose_lambda(two_mass, 2e-4)
    w_flex = 2 * math.pi * float(two_mass.modes().frequency_hz[0])
    assert ch.binding == "flexure"
    assert ch.lam == pytest.approx(w_flex / 5, rel=1e-15)
    assert ch.lam == pytest.approx(158.415, rel=1e-4)  # 2π·126.06 Hz / 5 (Table 1)
    slow = choose_lambda(two_mass, 1e-3)
    assert slow.binding == "sampling" and slow.lam == pytest.approx(50.0)
    assert choose_lambda(two_mass, 2e-4, override=100.0).lam == 100.0


def test_eta_rule():
    mech = BallScrewParams()
    ref = Sine(2e-6, 5.0)
    # from rest: e(0) = 0, ė(0) = A ω / l_p → S(0) = Ĵ A ω / l_p
    s0 = mech.inertia * 2e-6 * 2 * math.pi * 5.0 / mech.lead
    ch = choose_eta([ref], j_hat=mech.inertia, lam=150.0, lead=mech.lead, k_u=0.1,
                    reach_time=1e-4, eta_min=0.01)
    assert ch.S0 == pytest.approx(s0, rel=1e-14)
    assert ch.binding == "reach_time"
    assert ch.eta == pytest.approx(s0 / (0.1 * 1e-4), rel=1e-14)
    lazy = choose_eta([ref], j_hat=mech.inertia, lam=150.0, lead=mech.lead, k_u=0.1,
                      reach_time=1.0, eta_min=0.01)
    assert lazy.eta == 0.01 and lazy.binding == "eta_min"


def test_design_point_applies_the_rules(point, study):
    assert point.lam.binding == "flexure"
    assert point.phi.meets_spec
    rules = study.design
    for dl in point.phi.loops.values():
        assert dl.stable
        assert dl.margins.gain_margin_db >= rules.gm_min_db
        assert dl.margins.phase_margin_deg >= rules.pm_min_deg
    # the next smaller candidate was rejected with a reason
    smaller = [c for c in rules.phi_candidates if c < point.phi.phi]
    assert [r[0] for r in point.phi.rejected] == smaller
    assert point.params.gain == "variable" and point.params.kalman is not None
    assert point.K_fixed > point.eta.eta
    assert point.to_dict()["switching_gain"]["K_V"] == point.K_fixed


# ---------------------------------------------------------------------------------------
# robust stability certificate
# ---------------------------------------------------------------------------------------
def test_certificate_is_feasible_on_the_default_design(point, study):
    jf = study.uncertainty.inertia_factor
    s0 = study.uncertainty.friction["sigma0"]
    jh = point.params.j_hat
    cert = robust_certificate(point.mech, study.friction_true, point.params,
                              inertia=(jf[0] * jh, jf[1] * jh), sigma0=s0, K=point.K_fixed)
    assert cert.feasible, cert.failing
    assert cert.failing is None and len(cert.points) == 4
    assert cert.contraction < 1.0
    # independent verification: V(x) = |M x|² decreases at every vertex, i.e. with
    # P = MᵀM, A_iᵀ P A_i − P ≺ 0  <=>  ‖M A_i M⁻¹‖₂ < 1 (checked without the solver)
    assert cert.M is not None
    for pnt in cert.points:
        pl = two_mass_model(with_inertia(point.mech, pnt["inertia"]),
                            dataclasses.replace(study.friction_true, sigma0=pnt["sigma0"]))
        dl = discrete_loop(pl, point.params, K=point.K_fixed, with_margins=False)
        labels = list(dl.closed_loop.state_labels)
        idx = [labels.index(s) for s in cert.states]
        A = np.asarray(dl.closed_loop.A)[np.ix_(idx, idx)]
        G = np.linalg.solve(cert.M.T, (cert.M @ A).T).T
        assert np.linalg.norm(G, 2) < 1.0
    # the dropped states feed nothing else: the loop is block triangular in them
    dropped = [i for i, s in enumerate(labels) if s not in cert.states]
    Afull = np.asarray(dl.closed_loop.A)
    assert not np.any(Afull[np.ix_(idx, dropped)])
    assert cert.to_dict()["feasible"] is True


def test_certificate_names_the_failing_vertex_for_a_wide_inertia_range(point, study):
    jh = point.params.j_hat
    cert = robust_certificate(point.mech, study.friction_true, point.params,
                              inertia=(0.2 * jh, 5.0 * jh), sigma0=(20.0, 40.0),
                              K=point.K_fixed)
    assert not cert.feasible
    f = cert.failing
    assert f is not None
    assert f["inertia"] == pytest.approx(0.2 * jh)
    assert "unstable" in f["reason"] and "inertia=" in f["reason"]
    # independently: the named vertex's linearised loop has a pole outside the unit circle
    pl = two_mass_model(with_inertia(point.mech, f["inertia"]),
                        dataclasses.replace(study.friction_true, sigma0=f["sigma0"]))
    dl = discrete_loop(pl, point.params, K=point.K_fixed, with_margins=False)
    assert np.max(np.abs(np.linalg.eigvals(np.asarray(dl.closed_loop.A)))) > 1.0
    assert cert.to_dict()["failing_vertex"]["inertia"] == f["inertia"]


@pytest.mark.slow
def test_certificate_reports_no_common_lyapunov_function(point, study):
    jh = point.params.j_hat
    cert = robust_certificate(point.mech, study.friction_true, point.params,
                              inertia=(0.7 * jh, 2.0 * jh), sigma0=(10.0, 60.0),
                              K=point.K_fixed)
    assert all(p["spectral_radius"] < 1 for p in cert.points)  # every vertex is stable
    assert not cert.feasible
    assert "no common quadratic Lyapunov function" in cert.failing["reason"]


def test_with_inertia_lumps_the_change_in_the_rotor():
    mech = BallScrewParams()
    m = with_inertia(mech, 2 * mech.inertia)
    assert m.inertia == pytest.approx(2 * mech.inertia, rel=1e-14)
    assert (m.m1, m.m2) == (mech.m1, mech.m2)
    with pytest.raises(ValueError, match="reflected inertia"):
        with_inertia(mech, 1e-6)


# ---------------------------------------------------------------------------------------
# gain table
# ---------------------------------------------------------------------------------------
def test_small_gain_table(study):
    small = dataclasses.replace(study, grid=GridConfig(
        payload_kg=(0.0,), amplitude_m=(1e-6,), frequency_hz=(1.0, 2.0), t_final=0.2,
        t_start=0.05))
    tab = gain_table(small)
    assert len(tab.rows) == 2
    assert [r.frequency_hz for r in tab.rows] == [1.0, 2.0]
    for r in tab.rows:
        d = r.to_dict()
        assert all(math.isfinite(v) for v in d.values())
        assert r.lambda_per_s == pytest.approx(158.415, rel=1e-4)
        assert r.K_mean_V >= r.eta_V * (1 - 1e-12)  # K = |u − u_m| + η ≥ η
        assert r.K_peak_V >= r.K_mean_V
        assert 0 < r.rms_error_nm <= r.max_error_nm
    pt = design_point(small, references=[Sine(1e-6, 2.0)], t_final=0.2)
    assert tab.rows[1].K_fixed_V == pytest.approx(pt.K_fixed, rel=1e-15)
    assert tab.metadata["parameter_sha256"] == study.parameter_hash()
    assert tab.column("rms_error_nm").shape == (2,)


def test_gain_bound_uses_the_models_stribeck_exponent():
    """δ = 1 (exponential Stribeck curve): the bound is the sup of |F_ss,true − F̂_ss| over the
    reference's speeds, with F_ss from LuGre.steady_state at the box's vertices (an
    independent evaluation of the map). The former bound hard-coded δ = 2, which here
    gives twice the number (the last assertion)."""
    mech = BallScrewParams()
    nom = dataclasses.replace(NOMINAL, delta=1.0)
    unc = UncertaintySet(friction={"vs": (0.015, 0.025)})
    ref = Sine(2 * NOMINAL.vs * mech.lead / (2 * math.pi * 2.0), 2.0)  # peak θ̇d = 2 vs
    b = switching_gain_bound(mech.inertia, nom, unc, [ref], lead=mech.lead, k_u=0.1,
                             eta=0.0, t_final=0.5)
    t = np.arange(0.0, 0.5 + 1e-4, 2e-4)
    v = ref.evaluate(t)[1] / mech.lead
    f_hat = LuGre(nom).steady_state(v)
    expect = max(
        float(np.max(np.abs(LuGre(dataclasses.replace(nom, vs=vs)).steady_state(v) - f_hat)))
        for vs in (0.015, 0.025)
    )
    # rtol: both sides evaluate the same closed form on the same grid (rounding only)
    assert b.delta_max == pytest.approx(expect, rel=1e-12)
    g2 = max(
        float(np.max(np.abs(
            LuGre(dataclasses.replace(NOMINAL, vs=vs)).steady_state(v)
            - LuGre(NOMINAL).steady_state(v))))
        for vs in (0.015, 0.025)
    )
    assert g2 > 1.5 * expect  # 1.67e-3 vs 0.84e-3 N·m: δ = 2 would overstate the bound 2x


def test_gain_table_flags_rows_that_miss_their_target():
    """A row whose simulated rms error exceeds error_target_fraction of its amplitude is
    listed in GainTable.warnings, written into the CSV/JSON/C header, and warned."""
    import warnings as _w

    from smcdesign.design import GainRow, GainTable
    from smcdesign.export import gain_table_csv, gain_table_header, gain_table_json

    def row(amp: float, rms_nm: float) -> GainRow:
        return GainRow(payload_kg=0.0, amplitude_m=amp, frequency_hz=1.0, lambda_per_s=150.0,
                       phi_rad_per_s=0.1, eta_V=0.01, K_fixed_V=0.1, K_mean_V=0.01,
                       K_peak_V=0.02, rms_error_nm=rms_nm, max_error_nm=2 * rms_nm,
                       gain_margin_db=3.5, phase_margin_deg=40.0, flexure_hz=126.0)

    table = GainTable(rows=(row(1e-6, 5.0), row(5e-6, 584.0)), payload_kg=(0.0,),
                      amplitude_m=(1e-6, 5e-6), frequency_hz=(1.0,),
                      metadata={"error_target_fraction": 0.02, "version": "0.1.0"})
    # 2 % of 1 µm = 20 nm (met by 5 nm), of 5 µm = 100 nm (missed by 584 nm)
    assert len(table.warnings) == 1 and "584 nm exceeds the target 100 nm" in table.warnings[0]
    assert "# WARNING: row 1" in gain_table_csv(table)
    assert json.loads(gain_table_json(table))["warnings"] == list(table.warnings)
    assert " * WARNING: row 1" in gain_table_header(table)
    with _w.catch_warnings():
        _w.simplefilter("error")
        assert GainTable(rows=(row(1e-6, 5.0),), payload_kg=(0.0,), amplitude_m=(1e-6,),
                         frequency_hz=(1.0,), metadata={}).warnings == ()
