"""``smcdesign identify static|dynamic|drive``: fit measured data, write a fit JSON.

::

    smcdesign identify static  DATA --velocity-col V --force-col F [--asymmetric]
                               --out FIT.json [--robust] [--plot FILE.png]
    smcdesign identify dynamic DATA --time-col T --input-col U --position-col X
                               --static FIT.json --inertia J --out FIT.json [--plot FILE.png]
    smcdesign identify drive   DATA --time-col T --position-col X --force-col F
                               --out FIT.json [--plot FILE.png]

All take ``--scale SIGNAL=FACTOR`` (repeatable) to convert file units to SI, e.g.
``--scale velocity=1e-6`` for µm/s, and ``--quiet``. The fits are the library's
(:mod:`smcdesign.identification`); nothing is written unless the fit succeeds, the plot is
rendered before anything is written, and both files are written atomically
(:meth:`~smcdesign.identification.base.FitResult.save_with_plot`).
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Any

from smcdesign.cli import add_output_options, summary

__all__ = ["register"]


def _parse_scale(items: list[str] | None, roles: tuple[str, ...]) -> dict[str, float]:
    out: dict[str, float] = {}
    for item in items or []:
        name, sep, val = item.partition("=")
        if not sep:
            raise ValueError(f"--scale expects SIGNAL=FACTOR, got {item!r}")
        name = name.strip()
        if name not in roles:
            raise ValueError(f"--scale: unknown signal {name!r}; signals are {', '.join(roles)}")
        try:
            factor = float(val)
        except ValueError:
            raise ValueError(f"--scale {name}: {val!r} is not a number") from None
        if not math.isfinite(factor) or factor == 0:
            raise ValueError(f"--scale {name}: factor must be finite and non-zero")
        out[name] = factor
    return out


def _positive(text: str, what: str) -> float:
    try:
        val = float(text)
    except ValueError:
        raise ValueError(f"{what} must be a number, got {text!r}") from None
    if not math.isfinite(val) or val <= 0:
        raise ValueError(f"{what} must be a finite number > 0, got {text!r}")
    return val


def _check_plot_format(plot: str) -> None:
    fmt = Path(plot).suffix.lstrip(".").lower()
    if not fmt:
        raise ValueError(f"--plot {plot!r} needs a file suffix such as .png or .pdf")
    from matplotlib.backend_bases import FigureCanvasBase

    supported = FigureCanvasBase.get_supported_filetypes()
    if fmt not in supported:
        raise ValueError(
            f"--plot {plot!r}: format {fmt!r} is not supported; use one of "
            f"{', '.join(sorted(supported))}"
        )


def _check_paths(args: argparse.Namespace) -> None:
    out = Path(args.out)
    if out.suffix.lower() != ".json":
        raise ValueError(f"--out must name a .json file, got {args.out!r}")
    if out.is_dir():
        raise ValueError(f"--out {args.out!r} is a directory")
    if args.plot is not None:
        if Path(args.plot).resolve() == out.resolve():
            raise ValueError("--plot and --out must be different files")
        _check_plot_format(args.plot)
    data = Path(args.data).resolve()
    if data in (out.resolve(), Path(args.plot).resolve() if args.plot else None):
        raise ValueError("the output would overwrite the data file")


def _finish(result: Any, args: argparse.Namespace, what: str) -> int:
    """Write the fit JSON (and plot), then print the one-line summary ``what``."""
    _json, plot = result.save_with_plot(args.out, args.plot)
    written = f"{args.out}" + (f" and {plot}" if plot is not None else "")
    summary(args, f"wrote {written}: {what}")
    return 0


def _cmd_static(args: argparse.Namespace) -> int:
    from smcdesign.identification.data import load_data
    from smcdesign.identification.static import StaticFrictionFit

    _check_paths(args)
    scale = _parse_scale(args.scale, ("velocity", "force"))
    data = load_data(
        args.data, {"velocity": args.velocity_col, "force": args.force_col}, scale=scale
    )
    fit = StaticFrictionFit(asymmetric=args.asymmetric, robust=args.robust).fit(data)
    r: Any = fit.result_
    p = r.params
    return _finish(r, args, f"static fit of {r.n} points: Fc={p.fc:.6g} Fs={p.fs:.6g} "
                            f"vs={p.vs:.6g} sigma2={p.sigma2:.6g}, RMSE {r.rmse:.3g}, "
                            f"R2 {r.r2:.6f}")


def _cmd_dynamic(args: argparse.Namespace) -> int:
    from smcdesign.identification.data import load_data
    from smcdesign.identification.dynamic import DynamicFrictionFit
    from smcdesign.identification.static import StaticFrictionResult

    _check_paths(args)
    inertia = _positive(args.inertia, "--inertia [kg·m²]")
    static, stderr = StaticFrictionResult.load_params(args.static)
    scale = _parse_scale(args.scale, ("time", "input", "position"))
    data = load_data(
        args.data,
        {"time": args.time_col, "input": args.input_col, "position": args.position_col},
        scale=scale,
    )
    fit = DynamicFrictionFit(
        static, inertia, static_stderr=stderr, verbose=args.verbose
    ).fit(data)
    r: Any = fit.result_
    if not r.success:  # nothing is written for a fit that did not converge
        from smcdesign.errors import SolverError

        raise SolverError(f"dynamic fit {r.message}")
    return _finish(r, args, f"dynamic fit of {r.n} samples: sigma0={r.params.sigma0:.6g} "
                            f"sigma1={r.params.sigma1:.6g}, RMSE {r.rmse:.3g} rad "
                            f"({r.iterations} iterations)")


def _cmd_drive(args: argparse.Namespace) -> int:
    from smcdesign.identification.data import load_data
    from smcdesign.identification.drive import DriveFit

    _check_paths(args)
    scale = _parse_scale(args.scale, ("time", "position", "force"))
    data = load_data(
        args.data,
        {"time": args.time_col, "position": args.position_col, "force": args.force_col},
        scale=scale,
    )
    fit = DriveFit(coulomb="asymmetric" if args.asymmetric else "symmetric").fit(data)
    r: Any = fit.result_
    p = r.params
    return _finish(r, args, f"drive fit of {r.n} samples: J={p['inertia']:.6g} "
                            f"b={p['viscous']:.6g} Fc={p['coulomb']:.6g} "
                            f"offset={p['offset']:.6g}, condition {r.condition_number:.3g}")


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument("data", metavar="DATA", help="data file (.csv with header, .npz, .mat)")
    add_output_options(p, metavar="FIT.json",
                       out_help="fit JSON to write (parameters in SI units, listed in it)")
    p.add_argument("--plot", metavar="FILE.png",
                   help="also plot data, fit and residuals (format from the suffix)")
    p.add_argument(
        "--scale", action="append", metavar="SIGNAL=FACTOR",
        help="multiply a signal by FACTOR to get SI units, e.g. velocity=1e-6 for µm/s "
        "(repeatable)",
    )


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Add the ``identify`` command group."""
    p = sub.add_parser(
        "identify",
        help="fit friction / drive parameters to measured data",
        description="Identify LuGre friction and drive parameters from measured data.",
    )
    what = p.add_subparsers(dest="what", metavar="WHAT")
    what.required = True

    ps = what.add_parser(
        "static", help="Stribeck map from constant-velocity data (Fc, Fs, vs, sigma2)",
        description="Fit the Stribeck map Fc, Fs [N·m], vs [rad/s], sigma2 [N·m·s/rad].",
    )
    _common(ps)
    ps.add_argument("--velocity-col", required=True, metavar="V",
                    help="velocity column [rad/s] (after --scale)")
    ps.add_argument("--force-col", required=True, metavar="F",
                    help="friction torque column [N·m] (after --scale)")
    ps.add_argument("--asymmetric", action="store_true", help="fit each velocity side separately")
    ps.add_argument("--robust", action="store_true", help="Huber loss (robust to outliers)")
    ps.set_defaults(func=_cmd_static)

    pd = what.add_parser(
        "dynamic", help="sigma0, sigma1 from presliding time series",
        description="Fit the LuGre bristle stiffness sigma0 [N·m/rad] and damping sigma1 "
        "[N·m·s/rad] (IPOPT, output error) given a static fit.",
    )
    _common(pd)
    pd.add_argument("--time-col", required=True, metavar="T", help="time column [s]")
    pd.add_argument("--input-col", required=True, metavar="U",
                    help="input torque column [N·m] (after --scale)")
    pd.add_argument("--position-col", required=True, metavar="X",
                    help="position column [rad] (after --scale)")
    pd.add_argument("--static", required=True, metavar="FIT.json", help="static fit JSON")
    pd.add_argument("--inertia", required=True, metavar="J", help="inertia [kg·m²]")
    pd.add_argument("--verbose", action="store_true", help="print IPOPT progress")
    pd.set_defaults(func=_cmd_dynamic)

    pv = what.add_parser(
        "drive", help="inertia, viscous, Coulomb, offset from a trajectory",
        description="Fit inertia [kg·m²], viscous [N·m·s/rad], Coulomb and offset [N·m] "
        "from a position trajectory and the motor torque.",
    )
    _common(pv)
    pv.add_argument("--time-col", required=True, metavar="T", help="time column [s]")
    pv.add_argument("--position-col", required=True, metavar="X",
                    help="position column [rad] (after --scale)")
    pv.add_argument("--force-col", required=True, metavar="F",
                    help="motor torque column [N·m] (after --scale)")
    pv.add_argument(
        "--asymmetric", action="store_true",
        help="one Coulomb level per direction (then no separate offset)",
    )
    pv.set_defaults(func=_cmd_drive)
