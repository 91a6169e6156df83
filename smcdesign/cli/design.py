"""Sub-commands ``analyze``, ``gains`` and ``codegen`` (registered by :func:`register`).

Each runs on the bundled default study (``smcdesign/data/default.toml``) unless ``--config``
names another; only ``--out`` is required::

    smcdesign analyze --out A.json        # linear analysis + robust certificate (JSON)
    smcdesign gains --out T.csv|T.json|T.h   # gain table over the study grid
    smcdesign codegen --out DIR           # C code of the controller step + harness

A bad configuration raises :class:`~smcdesign.errors.ConfigError` naming the file, table
and key before anything is written (the CLI prints one line and exits with status 2).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path
from typing import Any

from smcdesign import __version__

__all__ = ["register", "run_analyze", "run_gains", "run_codegen", "analysis_report"]

_GAIN_SUFFIXES = (".csv", ".json", ".h")


def _json_safe(obj: Any) -> Any:
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {str(k): _json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_json_safe(v) for v in obj]
    if hasattr(obj, "item") and callable(obj.item):  # numpy scalars
        return _json_safe(obj.item())
    return obj


def analysis_report(study: Any) -> dict[str, Any]:
    """The full linear analysis of the study's default design as a JSON-ready dict.

    Keys: ``meta``, ``design``, ``error_dynamics``, ``reaching``, ``margins`` (the
    sampled-data loop: ZOH, computation delay, linearised controller with K frozen at the
    fixed-K equivalent, nominal plant), ``continuous_loop`` (boundary-layer loop, ideal
    measurement), ``discrete_closed_loop``, ``stability_map`` and ``robust_certificate``.
    """
    from smcdesign.analysis import (
        boundary_layer_loop,
        discrete_loop,
        error_dynamics,
        reaching_dynamics,
        stability_map,
    )
    from smcdesign.design import design_point, robust_certificate

    a = study.analysis
    pt = design_point(study, payload_kg=a.payload_kg)
    p = pt.params
    k_u = p.k_u
    K_fix = pt.K_fixed
    ed = error_dynamics(p.lam, p.j_hat, reaching_pole=K_fix * k_u / (p.j_hat * p.phi))
    reach = reaching_dynamics(
        pt.eta.S0, K_fix * k_u, pt.eta.eta * k_u, pt.gain_bound.delta_max,
        lam=p.lam, j_hat=p.j_hat, phi=p.phi,
    )
    cont = boundary_layer_loop(pt.plant_nominal, p, K=K_fix)
    dl = discrete_loop(pt.plant_nominal, p, K=K_fix)
    dl_low = discrete_loop(pt.plant_nominal, p, K=pt.eta.eta)
    smap = stability_map(pt.plant_nominal, p, a.lambda_grid, a.phi_grid, K=K_fix)
    unc = study.uncertainty
    jf = unc.inertia_factor
    s0 = unc.range_of("sigma0", study.friction_nominal)
    cert = robust_certificate(
        pt.plant_true, None, p, inertia=(jf[0] * p.j_hat, jf[1] * p.j_hat),
        sigma0=s0, K=K_fix, grid=a.certificate_grid,
    )
    margins = dl.margins.to_dict() if dl.margins is not None else {}
    margins["loop"] = ("sampled-data: ZOH at T, computation delay, linearised controller "
                       "step (K frozen at K_fixed), nominal plant in presliding")
    margins["K_V"] = K_fix
    disc = dl.to_dict()
    disc["K_V"] = K_fix
    disc["at_K_eta"] = {
        "K_V": pt.eta.eta,
        "max_pole_modulus": dl_low.max_pole_modulus,
        "margins": None if dl_low.margins is None else dl_low.margins.to_dict(),
    }
    return _json_safe({
        "meta": {
            "package": "smcdesign",
            "version": __version__,
            "study": study.name,
            "source": study.source,
            "parameter_sha256": study.parameter_hash(),
            "units": "torque N·m, angle rad, time s, slide m, command V",
        },
        "design": pt.to_dict(),
        "error_dynamics": ed.to_dict(),
        "reaching": reach.to_dict(),
        "margins": margins,
        "continuous_loop": cont.to_dict(),
        "discrete_closed_loop": disc,
        "stability_map": smap.to_dict(),
        "robust_certificate": cert.to_dict(),
    })


def _load(args: argparse.Namespace) -> Any:
    from smcdesign.design import load_study

    return load_study(args.config)


def run_analyze(args: argparse.Namespace) -> int:
    """``smcdesign analyze``: write the analysis report (JSON) to ``--out``."""
    from smcdesign._core.io import atomic_write_text

    out = Path(args.out)
    if out.suffix.lower() != ".json":
        raise ValueError(f"--out must be a .json file, got {str(out)!r}")
    study = _load(args)
    t0 = time.perf_counter()
    rep = analysis_report(study)
    atomic_write_text(out, json.dumps(rep, indent=2) + "\n")
    m = rep["margins"]
    cert = rep["robust_certificate"]
    print(
        f"wrote {out} ({time.perf_counter() - t0:.1f} s): lambda="
        f"{rep['error_dynamics']['lambda']:.4g} 1/s, GM={m.get('gain_margin_db')} dB, "
        f"PM={m.get('phase_margin_deg')} deg, max|z|="
        f"{rep['discrete_closed_loop']['max_pole_modulus']:.6f}, certificate "
        f"{'feasible' if cert['feasible'] else 'INFEASIBLE'}"
    )
    return 0


def run_gains(args: argparse.Namespace) -> int:
    """``smcdesign gains``: gain table to ``--out`` (.csv, .json or .h)."""
    from smcdesign.design import gain_table
    from smcdesign.export.ccode import write_gain_table

    out = Path(args.out)
    if out.suffix.lower() not in _GAIN_SUFFIXES:
        raise ValueError(
            f"--out must end in {', '.join(_GAIN_SUFFIXES)}, got {str(out)!r}"
        )
    study = _load(args)
    t0 = time.perf_counter()

    def progress(i: int, n: int) -> None:
        if not args.quiet:
            print(f"  row {i}/{n}", file=sys.stderr)

    table = gain_table(study, progress=progress)
    write_gain_table(table, out, prefix=args.prefix)
    print(f"wrote {out}: {len(table.rows)} rows ({time.perf_counter() - t0:.1f} s)")
    return 0


def run_codegen(args: argparse.Namespace) -> int:
    """``smcdesign codegen``: C code of the default design's controller into ``--out``."""
    from smcdesign.design import design_point
    from smcdesign.export.ccode import generate_controller_c

    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out must be a directory, got the file {str(out)!r}")
    study = _load(args)
    pt = design_point(study, payload_kg=study.analysis.payload_kg)
    code = generate_controller_c(
        pt.controller(), out, name=args.name, with_main=not args.no_main,
        metadata={"study": study.name, "parameter_sha256": study.parameter_hash(),
                  "design_point": pt.to_dict()},
    )
    files = [code.source, code.header, code.metadata] + ([code.harness] if code.harness
                                                         else [])
    print(f"wrote {', '.join(str(f) for f in files)}")
    return 0


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Add the ``analyze``, ``gains`` and ``codegen`` sub-commands."""
    cfg_help = "configuration TOML (default: the bundled smcdesign/data/default.toml)"

    p = sub.add_parser("analyze", help="linearised analysis and robust certificate (JSON)",
                       description=run_analyze.__doc__)
    p.add_argument("--out", required=True, help="output JSON file")
    p.add_argument("--config", default=None, help=cfg_help)
    p.set_defaults(func=run_analyze)

    p = sub.add_parser("gains", help="gain table over the study grid (CSV, JSON or C header)",
                       description=run_gains.__doc__)
    p.add_argument("--out", required=True, help="output file: .csv, .json or .h")
    p.add_argument("--config", default=None, help=cfg_help)
    p.add_argument("--prefix", default="smc_gains",
                   help="C identifier prefix of the header (default smc_gains)")
    p.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    p.set_defaults(func=run_gains)

    p = sub.add_parser("codegen", help="C code of the controller step (CasADi) + harness",
                       description=run_codegen.__doc__)
    p.add_argument("--out", required=True, help="output directory")
    p.add_argument("--config", default=None, help=cfg_help)
    p.add_argument("--name", default=None,
                   help="C function name (default: the controller's, e.g. vgsmc_step)")
    p.add_argument("--no-main", action="store_true", help="do not write the test harness")
    p.set_defaults(func=run_codegen)
