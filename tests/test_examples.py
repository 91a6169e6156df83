"""The user-facing examples run as a user runs them (a subprocess, the public API only)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def test_linear_stage_end_to_end(tmp_path: Path) -> None:
    """examples/linear_stage: identify (GMS rig, LuGre fit) -> design -> analyse -> simulate
    -> export C, from the config file alone."""
    out = tmp_path / "out"
    env = {**os.environ, "MPLBACKEND": "Agg"}
    proc = subprocess.run(
        [sys.executable, str(ROOT / "examples" / "linear_stage" / "run.py"), "--quick",
         "--out", str(out)], capture_output=True, text=True, env=env, cwd=tmp_path,
        timeout=600, check=False,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    s = json.loads((out / "summary.json").read_text())
    ident = s["identified"]
    # the mass from the closed-loop trajectory fit: 1 % (the drive fit's error on the
    # two-mass stage's rigid-body mode at these noise levels is ~1e-4 relative)
    assert ident["mass_kg"] == pytest.approx(ident["true_mass_kg"], rel=1e-2)
    # the fitted Coulomb level against the rig's GMS fc = 3 N (the static map of GMS is the
    # Stribeck curve, so the LuGre fit finds it): 5 % for the noise of the sweep
    assert ident["friction"]["fc"] == pytest.approx(3.0, rel=0.05)
    assert isinstance(ident["dynamic_fit_success"], bool) and ident["dynamic_fit_message"]
    d = s["design"]
    # λ: the load mode (914 Hz) / 5 would allow 1149 1/s; the sample rule λT <= 0.05 binds
    assert d["lambda_binding"] == "sampling" and d["lambda_per_s"] == pytest.approx(500.0)
    assert s["analysis"]["stable"] is True and s["analysis"]["max_pole_modulus"] < 1.0
    sim = s["simulation"]
    # a 1 µm, 2 Hz sine on a 1 nm encoder: tens of nm would mean a broken loop (the
    # stage reaches 4-6 nm); both controllers at the same boundary layer
    assert sim["vgsmc_rms_error_nm"] < 20.0 and sim["smc_rms_error_nm"] < 20.0
    c = s["export"]["c_vs_simulator"]
    if c is not None:  # a C compiler is present (it is in CI)
        # the same IEEE operations in the same order: bit-identical commands
        assert c["samples"] == 3000 and c["max_abs_diff_V"] <= 1e-12
    assert Path(s["export"]["source"]).is_file() and Path(s["export"]["header"]).is_file()
