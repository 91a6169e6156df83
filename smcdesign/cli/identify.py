"""``smcdesign identify static|dynamic|drive``: fit measured data, write a fit JSON.

::

    smcdesign identify static  DATA --velocity-col V --force-col F [--asymmetric]
                               --out FIT.json [--robust] [--plot FILE.png]
    smcdesign identify dynamic DATA --time-col T --input-col U --position-col X
                               --static FIT.json --inertia J --out FIT.json [--plot FILE.png]
    smcdesign identify drive   DATA --time-col T --position-col X --force-col F
                               --out FIT.json [--plot FILE.png]

All take ``--scale NAME=FACTOR`` (repeatable; NAME a signal or its column) to convert
file units to SI, e.g. ``--scale velocity=1e-6`` or ``--scale v_um_s=1e-6`` for µm/s,
``--columns MATRIX=NAME,...`` to name the columns of a matrix variable (or give a column
as ``MATRIX[k]``, a struct field as ``STRUCT.FIELD``), and ``--quiet``; a units row under a
CSV header is carried into the JSON's ``units`` and the plot. ``identify static
--bootstrap N`` gives bootstrap standard errors. The summary line adds the fit % and the
residual whiteness (:attr:`smcdesign.identification.FitResult.quality`). The fits are the library's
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


def _parse_scale(items: list[str] | None, roles: tuple[str, ...],
                 columns: tuple[str, ...] = ()) -> dict[str, float]:
    """``--scale NAME=FACTOR`` items: NAME a signal (role) or the column read for one."""
    out: dict[str, float] = {}
    for item in items or []:
        name, sep, val = item.partition("=")
        if not sep:
            raise ValueError(f"--scale expects SIGNAL=FACTOR or COLUMN=FACTOR, got {item!r}")
        name = name.strip()
        if name not in roles and name not in columns:
            cols = f" or its column ({', '.join(columns)})" if columns else ""
            raise ValueError(f"--scale: unknown signal {name!r}; use a signal "
                             f"({', '.join(roles)}){cols}")
        try:
            factor = float(val)
        except ValueError:
            raise ValueError(f"--scale {name}: {val!r} is not a number") from None
        if not math.isfinite(factor) or factor == 0:
            raise ValueError(f"--scale {name}: factor must be finite and non-zero")
        out[name] = factor
    return out


def _parse_matrix_columns(items: list[str] | None) -> dict[str, list[str]]:
    """``--columns VAR=a,b,c`` items: names of the columns of matrix variable VAR."""
    out: dict[str, list[str]] = {}
    for item in items or []:
        var, sep, names = item.partition("=")
        var = var.strip()
        if not sep or not var or not names.strip():
            raise ValueError(f"--columns expects MATRIX=NAME,NAME,..., got {item!r}")
        if var in out:
            raise ValueError(f"--columns: matrix {var!r} is named twice")
        out[var] = [n.strip() for n in names.split(",")]
    return out


def _load(args: argparse.Namespace, cols: dict[str, str], path: str | None = None) -> Any:
    """Read ``cols`` (role → column) of DATA (or ``path``) with ``--scale`` / ``--columns``.

    ``--scale`` names a signal or a column (the ``--*-col`` value); the data keep the
    units of a units row (``MeasuredData.units``) for the fit JSON and plot.
    """
    from smcdesign.identification.data import load_data

    matrix = _parse_matrix_columns(getattr(args, "columns", None))
    scale = _parse_scale(args.scale, tuple(cols), tuple(dict.fromkeys(cols.values())))
    return load_data(args.data if path is None else path, cols, scale=scale,
                     matrix_columns=matrix or None)


def _quality_text(result: Any) -> str:
    """``"; fit 98.1 %, residuals white (Ljung-Box p 0.42, 10 lags)"`` or ``""``."""
    q = getattr(result, "quality", None)
    if q is None or not math.isfinite(q.fit_percent):
        return ""
    text = f"; fit {q.fit_percent:.4g} %"
    if math.isfinite(q.whiteness_p):
        verdict = "white" if q.whiteness_p >= 0.05 else "correlated"
        text += (f", residuals {verdict} (Ljung-Box p {q.whiteness_p:.2g}, "
                 f"{q.lags} lags)")
    return text


def _count(text: str | None, what: str) -> int | None:
    """A non-negative integer option value (``None`` stays ``None``)."""
    if text is None:
        return None
    try:
        n = int(text)
    except ValueError:
        raise ValueError(f"{what} must be an integer >= 0, got {text!r}") from None
    if n < 0:
        raise ValueError(f"{what} must be an integer >= 0, got {text!r}")
    return n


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
    summary(args, f"wrote {written}: {what}{_quality_text(result)}"
            + (" (forced)" if forced else ""))
    return 0


def _fit(estimator: Any, data: Any, force: bool, quiet: bool = False) -> Any:
    """``estimator.fit(data)``, with the elapsed time on stderr while it runs (a terminal,
    not ``--quiet``); with ``--force`` refusals become recorded warnings."""
    from smcdesign._core.progress import Busy

    with Busy(f"fitting {type(estimator).__name__}", enabled=not quiet):
        return estimator.fit(data, force=True) if force else estimator.fit(data)


def _cmd_static(args: argparse.Namespace) -> int:
    from smcdesign.identification.static import StaticFrictionFit

    _check_paths(args, {"--velocity-col": args.velocity_col, "--force-col": args.force_col})
    data = _load(args, {"velocity": args.velocity_col, "force": args.force_col})
    delta_free = args.delta.strip().lower() == "free"
    est = StaticFrictionFit(
        asymmetric=args.asymmetric, robust=args.robust, stribeck=args.stribeck,
        bootstrap=_count(args.bootstrap, "--bootstrap") or 0,
        random_state=_count(args.seed, "--seed"),
        units=data.unit_labels({"velocity": "rad/s", "force": "N·m"}),
        fit_delta=delta_free, delta=2.0 if delta_free else _positive(args.delta, "--delta"),
        velocity_resolution=(None if args.velocity_resolution is None else _positive(
            args.velocity_resolution, "--velocity-resolution [rad/s]")),
    )
    fit = _fit(est, data, args.force, args.quiet)
    r: Any = fit.result_
    p = r.params
    return _finish(r, args, f"static fit of {r.n} points: Fc={p.fc:.6g} Fs={p.fs:.6g} "
                            f"vs={p.vs:.6g} sigma2={p.sigma2:.6g} ({p.shape()} Stribeck term), "
                            f"RMSE {r.rmse:.3g}, "
                            f"R2 {r.r2:.6f}", getattr(fit, "forced_", None))


def _cmd_dynamic(args: argparse.Namespace) -> int:
    from smcdesign.identification.dynamic import DynamicFrictionFit
    from smcdesign.identification.static import StaticFrictionResult

    _check_paths(args, {"--time-col": args.time_col, "--input-col": args.input_col,
                        "--position-col": args.position_col})
    inertia = _positive(args.inertia, "--inertia [kg·m²]")
    static, stderr = StaticFrictionResult.load_params(args.static)
    data = _load(args, {"time": args.time_col, "input": args.input_col,
                        "position": args.position_col})
    from smcdesign._core.progress import Busy

    with Busy("fitting DynamicFrictionFit (IPOPT)", enabled=not (args.quiet or args.verbose)):
        fit = DynamicFrictionFit(
            static, inertia, static_stderr=stderr, verbose=args.verbose,
            time_budget=_positive(args.time_budget, "--time-budget [s]"),
            position_resolution=(None if args.position_resolution is None else _positive(
                args.position_resolution, "--position-resolution [rad]")),
        ).fit(data)
    r: Any = fit.result_
    if not r.success:  # nothing is written for a fit that did not converge
        from smcdesign.errors import SolverError

        raise SolverError(f"dynamic fit {r.message}")
    return _finish(r, args, f"dynamic fit of {r.n} samples: sigma0={r.params.sigma0:.6g} "
                            f"sigma1={r.params.sigma1:.6g}, RMSE {r.rmse:.3g} rad "
                            f"({r.iterations} iterations)")


def _cmd_drive(args: argparse.Namespace) -> int:
    from smcdesign.identification.drive import DriveFit

    _check_paths(args, {"--time-col": args.time_col, "--position-col": args.position_col,
                        "--force-col": args.force_col})
    cols = {"time": args.time_col, "position": args.position_col, "force": args.force_col}
    data = _load(args, cols)
    # the validation record is read before the fit, so that a bad file fails early
    vdata = _load(args, cols, args.validate) if args.validate else None
    est = DriveFit(coulomb="asymmetric" if args.asymmetric else "symmetric",
                   processing=args.processing, offset=not args.no_offset,
                   nonnegative=args.nonnegative)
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
        "--scale", action="append", metavar="NAME=FACTOR",
        help="multiply a signal by FACTOR to get SI units; NAME is the signal or its column, "
        "e.g. velocity=1e-6 or v_um_s=1e-6 for µm/s, t_ms=1e-3 for ms (repeatable). With a "
        "units row under the header, the fit JSON and plot carry the units",
    )
    p.add_argument(
        "--columns", action="append", metavar="MATRIX=NAME,NAME,...",
        help="name the columns of an N×k matrix variable (.mat, .npz) to use them as "
        "--*-col values, e.g. data=t,x,F; or give a column as MATRIX[k] (k from 1, as "
        "MATLAB's data(:,k)) and a struct field as STRUCT.FIELD (repeatable)",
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
    ps.add_argument("--bootstrap", default="0", metavar="N",
                    help="standard errors, covariance and correlation from N pairs-bootstrap "
                    "refits (robust spread; default 0: Gauss-Newton); the resample counts go "
                    "in the JSON's fit.bootstrap")
    ps.add_argument("--seed", default=None, metavar="S",
                    help="seed of the bootstrap resampling (default: a fresh one)")
    ps.add_argument("--stribeck", choices=("either", "falling", "rising"), default="either",
                    help="sign of the Stribeck term per side: either (default; the JSON's "
                    "\"stribeck\" says which was found), falling (Fs >= Fc) or rising "
                    "(Fs < Fc)")
    ps.add_argument("--delta", default="2", metavar="DELTA|free",
                    help="Stribeck exponent: a number (fixed, default 2) or 'free' (fitted)")
    ps.add_argument("--velocity-resolution", metavar="DV",
                    help="velocity resolution [rad/s, after --scale]: points slower than 10 "
                    "resolutions are excluded (and said)")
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
    pd.add_argument("--time-budget", default="120", metavar="S",
                    help="CPU-time budget of the solve [s] (default 120); a fit that runs "
                    "out of it is reported as not converged and nothing is written")
    pd.add_argument("--position-resolution", metavar="DX",
                    help="encoder resolution [rad, after --scale] (default: the data's "
                    "quantization step); a motion of fewer than 3 counts is refused")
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
    pv.add_argument("--no-offset", action="store_true",
                    help="fit no constant torque offset (symmetric Coulomb)")
    pv.add_argument("--nonnegative", action="store_true",
                    help="constrain viscous and Coulomb >= 0 (bounded least squares; a "
                    "coefficient held on 0 is named in the JSON's message)")
    _force_option(pv)
    pv.set_defaults(func=_cmd_drive)
