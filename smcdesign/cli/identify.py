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
(:mod:`smcdesign.identification`). Before anything is read, the outputs are checked
(:func:`smcdesign.cli.check_outputs`: not an input — DATA, ``--static`` —, their folder
exists), the ``--plot`` format is known and the column options name different columns.
Nothing is written unless the fit succeeds and passes the plausibility checks of
:mod:`smcdesign.identification.sanity`; ``--force`` (static, drive) writes such a fit
anyway, listing the reasons in the JSON's ``"forced"``. The plot and the JSON are both
rendered first, then written all or nothing, the JSON last
(:func:`smcdesign.cli.write_files`).
"""

from __future__ import annotations

import argparse
import io
import json
import math
from pathlib import Path
from typing import Any

from smcdesign.cli import OUT_FOLDER_NOTE, add_output_options, check_outputs, summary, write_files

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


def _check_paths(args: argparse.Namespace, columns: dict[str, str]) -> None:
    """Output names, plot format, distinct columns, and outputs that are not inputs."""
    out = Path(args.out)
    if out.suffix.lower() != ".json":
        raise ValueError(f"--out must name a .json file, got {args.out!r}")
    if args.plot is not None:
        _check_plot_format(args.plot)
    seen: dict[str, str] = {}
    for option, column in columns.items():
        if column in seen:
            raise ValueError(f"{seen[column]} and {option} name the same column {column!r}")
        seen[column] = option
    check_outputs([("--out", args.out), ("--plot", args.plot)],
                  [("DATA", args.data), ("--static", getattr(args, "static", None))])


def _finish(result: Any, args: argparse.Namespace, what: str,
            forced: list[str] | None = None) -> int:
    """Render the plot and the fit JSON, write both (JSON last), print the summary ``what``.

    ``forced``: reasons the fit was refused and written anyway (``--force``), stored in the
    JSON as ``"forced"``.
    """
    from smcdesign._core.io import json_safe

    files: list[tuple[str, bytes]] = []
    if args.plot is not None:
        fmt = Path(args.plot).suffix.lstrip(".").lower()
        buf = io.BytesIO()
        try:
            result.plot().savefig(buf, format=fmt, dpi=110)
        except ValueError as exc:
            raise ValueError(f"{args.plot}: {exc}") from None
        files.append((args.plot, buf.getvalue()))
    payload = result.to_dict()
    if forced:
        payload["forced"] = list(forced)
    text = json.dumps(json_safe(payload), indent=2, allow_nan=False) + "\n"
    files.append((args.out, text.encode("utf-8")))
    write_files(files)
    written = f"{args.out}" + (f" and {args.plot}" if args.plot is not None else "")
    summary(args, f"wrote {written}: {what}" + (" (forced)" if forced else ""))
    return 0


def _fit(estimator: Any, data: Any, force: bool, quiet: bool = False) -> Any:
    """``estimator.fit(data)``, with the elapsed time on stderr while it runs (a terminal,
    not ``--quiet``); with ``--force`` refusals become recorded warnings."""
    from smcdesign._core.progress import Busy

    with Busy(f"fitting {type(estimator).__name__}", enabled=not quiet):
        return estimator.fit(data, force=True) if force else estimator.fit(data)


def _cmd_static(args: argparse.Namespace) -> int:
    from smcdesign.identification.data import load_data
    from smcdesign.identification.static import StaticFrictionFit

    _check_paths(args, {"--velocity-col": args.velocity_col, "--force-col": args.force_col})
    scale = _parse_scale(args.scale, ("velocity", "force"))
    data = load_data(
        args.data, {"velocity": args.velocity_col, "force": args.force_col}, scale=scale
    )
    est = StaticFrictionFit(asymmetric=args.asymmetric, robust=args.robust)
    fit = _fit(est, data, args.force, args.quiet)
    r: Any = fit.result_
    p = r.params
    return _finish(r, args, f"static fit of {r.n} points: Fc={p.fc:.6g} Fs={p.fs:.6g} "
                            f"vs={p.vs:.6g} sigma2={p.sigma2:.6g}, RMSE {r.rmse:.3g}, "
                            f"R2 {r.r2:.6f}", getattr(fit, "forced_", None))


def _cmd_dynamic(args: argparse.Namespace) -> int:
    from smcdesign.identification.data import load_data
    from smcdesign.identification.dynamic import DynamicFrictionFit
    from smcdesign.identification.static import StaticFrictionResult

    _check_paths(args, {"--time-col": args.time_col, "--input-col": args.input_col,
                        "--position-col": args.position_col})
    inertia = _positive(args.inertia, "--inertia [kg·m²]")
    static, stderr = StaticFrictionResult.load_params(args.static)
    scale = _parse_scale(args.scale, ("time", "input", "position"))
    data = load_data(
        args.data,
        {"time": args.time_col, "input": args.input_col, "position": args.position_col},
        scale=scale,
    )
    from smcdesign._core.progress import Busy

    with Busy("fitting DynamicFrictionFit (IPOPT)", enabled=not (args.quiet or args.verbose)):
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

    _check_paths(args, {"--time-col": args.time_col, "--position-col": args.position_col,
                        "--force-col": args.force_col})
    scale = _parse_scale(args.scale, ("time", "position", "force"))
    cols = {"time": args.time_col, "position": args.position_col, "force": args.force_col}
    data = load_data(args.data, cols, scale=scale)
    # the validation record is read before the fit, so that a bad file fails early
    vdata = load_data(args.validate, cols, scale=scale) if args.validate else None
    est = DriveFit(coulomb="asymmetric" if args.asymmetric else "symmetric",
                   processing=args.processing)
    fit = _fit(est, data, args.force, args.quiet)
    r: Any = fit.result_
    vmsg = ""
    if vdata is not None:
        rel = fit.validate(vdata)
        vmsg = f"; relative force error {rel:.3g} % on {args.validate}"
        fitted = r

        class _Validated:  # the fit JSON with a "validation" entry; same plot
            def to_dict(self) -> dict[str, Any]:
                d: dict[str, Any] = fitted.to_dict()
                d["validation"] = {"data": str(args.validate),
                                   "relative_force_error_percent": rel}
                return d

            def plot(self) -> Any:
                return fitted.plot()

        out: Any = _Validated()
    else:
        out = r
    forced = list(getattr(fit, "forced_", None) or [])
    if not r.success:  # rank-deficient: the parameters are arbitrary along some directions
        if not args.force:
            from smcdesign.errors import FitError

            raise FitError(f"drive fit refused: {r.message}; --force writes it anyway")
        forced.append(r.message)
    p = r.params
    return _finish(out, args, f"drive fit of {r.n} samples: J={p['inertia']:.6g} "
                              f"b={p['viscous']:.6g} Fc={p['coulomb']:.6g} "
                              f"offset={p['offset']:.6g}, condition "
                              f"{r.condition_number:.3g}{vmsg}",
                   forced)


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument("data", metavar="DATA", help="data file (.csv with header, .npz, .mat)")
    add_output_options(p, metavar="FIT.json",
                       out_help="fit JSON to write (parameters in SI units, listed in it); "
                       f"{OUT_FOLDER_NOTE}")
    p.add_argument("--plot", metavar="FILE.png",
                   help="also plot data, fit and residuals (format from the suffix; written "
                   "together with the JSON, or neither)")
    p.add_argument(
        "--scale", action="append", metavar="SIGNAL=FACTOR",
        help="multiply a signal by FACTOR to get SI units, e.g. velocity=1e-6 for µm/s "
        "(repeatable)",
    )


def _force_option(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--force", action="store_true",
        help="write a fit that fails the plausibility checks (too few speeds, sign-reversed "
        "or all-zero force, values beyond ±1e12 SI, a parameter on its bound or of the wrong "
        'sign) anyway: the reasons are warned and listed in the JSON\'s "forced"',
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
    _force_option(ps)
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
    pv.add_argument(
        "--processing", choices=("filtered", "idim"), default="filtered",
        help="signal processing: 'filtered' (default; same filter on position, torque and "
        "Coulomb regressor, dead-band) or 'idim' (published IDIM-LS: Butterworth on "
        "position and force, parallel decimation of force and regressors)",
    )
    pv.add_argument(
        "--validate", metavar="DATA2",
        help="cross-test validation record (same columns and --scale): its relative force "
        "error 100·|y − Φθ|/|y| [%%] is printed and stored in the JSON's \"validation\"",
    )
    _force_option(pv)
    pv.set_defaults(func=_cmd_drive)
