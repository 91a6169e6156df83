"""A linear-motor stage end to end, written only against smcdesign's public API and a config.

    python examples/linear_stage/run.py [--out DIR] [--quick]

1. **measure → identify**: virtual experiments on the rig of ``stage.toml`` (its friction is
   a GMS model, outside the LuGre family that is fitted) give the static map, the moving mass
   and σ0, σ1 — the truth only generates the data;
2. **design**: the design rules of ``[design]`` applied to the *identified* plant (λ from the
   load mode and the sample rate, η from the reaching time, the switching-gain bound over the
   ``[uncertainty]`` box, φ from the margins of the sampled loop);
3. **analyse**: the sampled-data loop linearised in presliding (python-control), its poles
   and margins;
4. **simulate**: the designed controller in closed loop on the rig (true plant, encoder,
   delay, DAC), against a conventional fixed-gain SMC with the same boundary layer;
5. **export**: the controller step as C, compiled and run against the simulator's controller.

Writes ``DIR/summary.json`` and the C sources under ``DIR/c``; prints the summary.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path

import numpy as np

from smcdesign.analysis import discrete_loop
from smcdesign.config import load_config
from smcdesign.design import design_point, study_from_config
from smcdesign.export import compile_c, find_c_compiler, generate_controller_c
from smcdesign.rig import Rig, identify_rig
from smcdesign.sim.metrics import rms_error

HERE = Path(__file__).resolve().parent


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", type=Path, default=HERE / "stage.toml")
    ap.add_argument("--out", type=Path, default=Path("linear_stage_out"))
    ap.add_argument("--quick", action="store_true", help="shorter experiments and runs")
    args = ap.parse_args(argv)

    import time

    clock = {"start": time.perf_counter()}
    cfg = load_config(args.config)
    rig = Rig(cfg)
    true_mass = cfg.plant.rigid_inertia  # for the summary only: the design never sees it

    # 1. measure -> identify (the fitted family is LuGre; the rig's friction is GMS)
    ident = identify_rig(rig.plant, rig.T, rig.instruments, speeds=(2e-4, 0.05),
                         n_speeds=6 if args.quick else 10, force_noise_std=0.02,
                         trajectory_duration=1.0 if args.quick else 3.0, seed=3,
                         trajectory_amplitudes=(2e-3, 6e-4, 6e-4),  # m: a 4 mm stroke
                         presliding_hold=0.03 if args.quick else 0.1,
                         presliding_ramp=0.2 if args.quick else 0.6,
                         # the fitted LuGre cannot match GMS presliding exactly; IPOPT
                         # creeps near the optimum (2 % in sigma0 from iteration 40 to 200)
                         dynamic_options={"max_iter": 40 if args.quick else 200,
                                          "shooting_interval": 20})
    clock["identify"] = time.perf_counter()
    nominal = cfg.nominal_plant.with_friction(ident.friction).with_rigid_inertia(ident.inertia)

    # 2. design on the identified plant
    study = study_from_config(cfg)
    study = dataclasses.replace(study, plant_nominal=nominal, mech=nominal.mech,
                                friction_nominal=ident.friction)
    point = design_point(study)
    clock["design"] = time.perf_counter()

    # 3. analyse the sampled loop (nominal plant, K frozen at the fixed-gain equivalent)
    loop = discrete_loop(point.plant_nominal, point.params, K=point.K_fixed)
    clock["analyse"] = time.perf_counter()

    # 4. simulate on the rig: the design vs the conventional SMC at the same φ and mean K
    duration = 0.3 if args.quick else cfg.duration
    vg = rig.run(controller=point.controller(), duration=duration)
    k_mean = float(np.mean(vg.signals["K"]))
    fixed = dataclasses.replace(point.params, gain="fixed", K=k_mean)
    from smcdesign.controllers import SlidingModeController

    fx = rig.run(controller=SlidingModeController(fixed, name="smc"), duration=duration)
    t = vg.t[:-1]
    t0 = 0.1
    clock["simulate"] = time.perf_counter()

    # 5. export the controller step as C and check it against the simulator's step
    code = generate_controller_c(point.controller(), args.out / "c", name="stage_vgsmc",
                                 metadata={"config": str(args.config)})
    c_check: dict | None = None
    if find_c_compiler() is not None:
        import subprocess

        exe = compile_c(code.sources(), args.out / "c" / "stage_vgsmc_harness")
        r, rd, rdd = cfg.reference.evaluate(t)
        x0 = point.controller().initial_state(0.0)
        stdin = " ".join(f"{v:.17g}" for v in x0) + "\n" + "\n".join(
            f"{a:.17g} {b:.17g} {c:.17g} {d:.17g}"
            for a, b, c, d in zip(vg.signals["y"], r, rd, rdd, strict=True)) + "\n"
        out = subprocess.run([str(exe)], input=stdin, capture_output=True, text=True,
                             check=True).stdout
        v_c = np.array([float(line.split()[0]) for line in out.splitlines()])
        c_check = {"executable": str(exe), "samples": int(v_c.size),
                   "max_abs_diff_V": float(np.max(np.abs(v_c - vg.signals["v_cmd"])))}

    clock["export"] = time.perf_counter()
    marks = list(clock.items())
    summary = {
        "seconds": {k: round(b - a, 2) for (_, a), (k, b) in zip(marks, marks[1:], strict=False)},
        "identified": {
            "mass_kg": ident.inertia, "true_mass_kg": true_mass,
            "friction": ident.friction.to_dict(),
            "static_fit_rmse_N": ident.static_fit["fit"]["rmse"],
            "dynamic_fit_success": ident.dynamic_fit["success"],
            "dynamic_fit_message": ident.dynamic_fit["message"],
            "warnings": list(ident.warnings),
        },
        "design": {
            "lambda_per_s": point.lam.lam, "lambda_binding": point.lam.binding,
            "eta_V": point.eta.eta, "K_bound_V": point.K_fixed, "phi_m_per_s": point.phi.phi,
        },
        "analysis": {
            "stable": bool(loop.stable), "max_pole_modulus": float(loop.max_pole_modulus),
            "gain_margin_db": loop.margins.gain_margin_db if loop.margins else None,
            "phase_margin_deg": loop.margins.phase_margin_deg if loop.margins else None,
        },
        "simulation": {
            "vgsmc_rms_error_nm": 1e9 * rms_error(t, vg.signals["r"], vg.signals["y"], t0),
            "smc_rms_error_nm": 1e9 * rms_error(t, fx.signals["r"], fx.signals["y"], t0),
            "K_mean_V": k_mean,
        },
        "export": {"source": str(code.source), "header": str(code.header),
                   "c_vs_simulator": c_check},
    }
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n",
                                           encoding="utf-8")
    json.dump(summary, sys.stdout, indent=2)
    print()
    return summary


if __name__ == "__main__":
    main()
