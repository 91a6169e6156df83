"""Drive-parameter fit (inertia, viscous, Coulomb, offset) from a position/torque trajectory.

Model, at screw speeds outside a dead-band around zero::

    u = J a + b v + Fc sign(v) + offset            (symmetric)
    u = J a + b v + Fc+ [v > 0] − Fc− [v < 0]     (per direction; the offset is then not
                                                   separable from the two levels)

Processing: the recorded torque (held over each sample, ZOH) is first shifted by half a
sample to the sample instants (``zoh_align``); position and torque are then low-pass
filtered with the *same* zero-phase Butterworth filter (``scipy.signal.sosfiltfilt``), so the
linear relation between them is preserved; velocity and acceleration are central
differences of the filtered position (accurate to (ωT)²/6 well inside the pass band). The
Coulomb regressor sign(v) (and the constant) is built at the full rate and passed through the
same filter, so that it is smeared at reversals exactly like the torque. The filter's edge
transients are trimmed and the signals decimated. Samples with |v| below the dead-band,
widened by one filter period each way, are excluded (presliding, Stribeck and the bristle
transient after reversals are not Coulomb friction). The linear least-squares problem is
solved on column-scaled regressors; its condition number is reported and warned about when
large. Standard errors come from a delete-one-block jackknife over contiguous time blocks
(each a few filter periods long), because the residuals of filtered, densely sampled data
are autocorrelated and only a few hundred decimated samples survive the dead-band; a
Newey-West (Bartlett) covariance, the former default and still available, comes out too
small there (≈ 0.75× the actual scatter of the inertia on 2 s of 5 kHz data, 0.6–0.7× for
viscous and Coulomb). The estimate itself is unbiased: on the trajectory of the bundled
example the mean inertia error over 200 torque-noise draws is +0.03 % ± 0.03 %, and the
torque-record noise scatters it by 0.43 % (2 s record). The fit works on closed-loop data:
the torque is correlated with the measurement noise only at the (filtered-out) high
frequencies.

``processing="idim"`` is the standard IDIM-LS processing as published for the EMPS benchmark
(Janot, Gautier, Brunot, "Data Set and Reference Models of EMPS", 2019): the position is
low-pass filtered with a zero-phase Butterworth filter (``scipy.signal.filtfilt``, cut-off by
default fs/10 — 100 Hz at the EMPS's 1 kHz, five times its 20 Hz position-loop bandwidth, the
description's rule ω_fq ≥ 5 ω_dyn); velocity and acceleration are central differences of it;
the force is passed through the same Butterworth filter; then the force and every regressor
column (acceleration, velocity, sign of the velocity, constant) are decimated in parallel by
the same decimation filter (``scipy.signal.decimate``, zero-phase order-8 Chebyshev, cut-off
0.8·fs/(2·k); the default k = fs/cut-off puts it at 0.4× the Butterworth cut-off, 40 Hz on the
EMPS, the description's ω_Fp ≥ 2 ω_dyn). No dead-band is applied unless ``deadband`` is given.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.signal import butter, decimate, filtfilt, sosfiltfilt

from smcdesign.errors import DataError, FitError
from smcdesign.identification._common import (
    VERSION,
    fit_metrics,
    new_figure,
    save_or_return,
    warn,
    write_json,
)
from smcdesign.identification.base import Choice, Estimator, FitResult, Integer, Real
from smcdesign.identification.data import MeasuredData
from smcdesign.identification.uncertainty import (
    block_jackknife,
    newey_west,
    stderr_from_covariance,
)

__all__ = ["DriveFit", "DriveFitResult"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class DriveFitResult(FitResult):
    """Result of a drive fit (maps to the ``drive-fit`` JSON).

    Attributes
    ----------
    params : dict of str to float
        ``inertia`` [kg·m²], ``viscous`` [N·m·s/rad], ``coulomb`` [N·m] and ``offset``
        [N·m] (symmetric) or ``coulomb`` / ``coulomb_neg`` (per direction, ``offset`` 0).
    stderr : dict of str to float
        Standard errors (block jackknife, or Newey-West on request).
    condition_number : float
        2-norm condition number of the column-scaled regressor.
    time, force, predicted, residuals : ndarray
        The samples used (after filtering, decimation and dead-band) [s], [N·m].
    velocity, acceleration : ndarray
        Their estimated speed [rad/s] and acceleration [rad/s²].
    rmse, r2 : float
        Torque RMSE [N·m] and R².
    n, n_total : int
        Samples used and samples in the data.
    cutoff_hz, deadband : float
        Filter cut-off [Hz] and dead-band [rad/s] used.
    units : dict
        Unit labels of ``time``, ``position``, ``force`` (the data's units row, else SI) and
        of the ``inertia`` and ``viscous`` coefficients; used by the JSON and :meth:`plot`.
    success : bool
        Whether the linear least-squares solution is unique and finite: the column-scaled
        regressor has full rank (``numpy.linalg.lstsq``'s rank, tolerance
        ``ε·max(n, p)·σ_max``) and the coefficients are finite. An ill-conditioned but full
        rank regressor is a success (with a warning above ``cond_threshold``; its standard
        errors show the weak directions).
    message : str
        Rank and condition number; for a rank-deficient regressor the parameters that are
        not separable; why standard errors are missing, if they are.
    covariance : ndarray or None
        Covariance of the coefficients in the order of the ``stderr`` keys (block jackknife,
        or Newey-West); ``None`` when it could not be formed (a leave-one-block-out or the
        full regressor is rank deficient), the standard errors then being ``inf``.
    """

    params: Mapping[str, float]
    stderr: Mapping[str, float]
    condition_number: float
    time: FloatArray
    force: FloatArray
    predicted: FloatArray
    residuals: FloatArray
    velocity: FloatArray
    acceleration: FloatArray
    rmse: float
    r2: float
    n: int
    n_total: int
    cutoff_hz: float
    deadband: float
    processing: str = "filtered"
    decimation: int = 1
    units: Mapping[str, str] = dataclasses.field(
        default_factory=lambda: {
            "time": "s", "position": "rad", "force": "N·m", "inertia": "kg·m²",
            "viscous": "N·m·s/rad",
        }
    )

    KIND = "drive-fit"

    def interval(self, name: str, k: float = 3.0) -> tuple[float, float]:
        """``value ± k·stderr``."""
        val, s = self.params[name], self.stderr[name]
        return (val - k * s, val + k * s)

    def to_dict(self) -> dict[str, Any]:
        """The fit JSON structure (``covariance`` rows/columns in the ``stderr`` key order)."""
        return {
            "kind": self.KIND,
            "smcdesign": VERSION,
            "units": dict(self.units),
            "params": dict(self.params),
            "stderr": dict(self.stderr),
            "fit": {
                "rmse": self.rmse, "r2": self.r2, "n": self.n, "n_total": self.n_total,
                "condition_number": self.condition_number, "cutoff_hz": self.cutoff_hz,
                "deadband": self.deadband, "processing": self.processing,
                "decimation": self.decimation,
            },
            **self._status_dict(),
        }

    def save(self, path: str | Path) -> Path:
        """Write :meth:`to_dict` as JSON (atomic)."""
        return write_json(path, self.to_dict())

    def plot(self, path: str | Path | None = None) -> Any:
        """Measured (filtered) and fitted torque and the residuals against time."""
        fig, (ax, axr) = new_figure(2, sharex=True)
        un = self.units
        force = un.get("force", "N·m")
        ax.plot(self.time, self.force, ".", ms=2, label="force (filtered)")
        ax.plot(self.time, self.predicted, ".", ms=1.5, label="fit")
        ax.set_ylabel(f"force [{force}]")
        ax.legend()
        axr.plot(self.time, self.residuals, ".", ms=2)
        axr.set_ylabel(f"residual [{force}]")
        axr.set_xlabel(f"time [{un.get('time', 's')}]")
        p = self.params
        ax.set_title(
            f"drive fit: J={p['inertia']:.4g} {un.get('inertia', 'kg·m²')}, "
            f"b={p['viscous']:.3g} {un.get('viscous', '')}, "
            f"Fc={p['coulomb']:.3g} {force}, cond {self.condition_number:.3g}"
        )
        for a in (ax, axr):
            a.grid(True, alpha=0.3)
        return save_or_return(fig, path)


class DriveFit(Estimator):
    """Least-squares estimator of inertia, viscous and Coulomb friction and torque offset.

    Parameters
    ----------
    cutoff_hz : float, optional
        Low-pass cut-off [Hz] (default: the smaller of 1/20 of the sampling rate and 50 Hz,
        well below the slide's flexure mode).
    filter_order : int
        Butterworth order (applied forward and backward, so the effective order doubles).
    decimate : int, optional
        Keep every k-th sample after filtering (default: sampling rate / (10·cut-off)).
    deadband : float, optional
        Speeds |v| below this [rad/s] are excluded (default 10 % of the largest |v|).
    coulomb : {"symmetric", "asymmetric"}
        One Coulomb level plus an offset, or one level per direction (no offset).
    zoh_align : bool, optional
        Average consecutive torque samples (u_{k−1} + u_k)/2: a torque held over
        [t_k, t_{k+1}) acts, at t_k, half from each side (default True with
        ``processing="filtered"``, False with ``"idim"``: the published IDIM-LS does not shift
        the force, and on the EMPS record, whose force is the controller output computed
        from the position of the same sample, the half-sample shift moves the viscous
        estimate by +2 % and the Coulomb by −1.6 %).
    stderr_method : {"jackknife", "newey-west"}
        Standard errors from a delete-one-block jackknife over contiguous time blocks
        (default), or from a Newey-West (Bartlett) covariance with lag ``hac_lag``. The
        Newey-West errors come out too small on typical records: after the dead-band only a
        few hundred decimated samples remain, correlated over a filter period, and the
        Bartlett-weighted sum of the (regressor-orthogonal) residual products is biased low
        (on 2 s of 5 kHz data, about 0.75× the actual scatter of the inertia, and varying
        ±30 % between records).
    n_blocks : int, optional
        Number of jackknife blocks (default: as many blocks of at least two cut-off periods
        as the record holds, at most 40 and at least 8).
    hac_lag : int, optional
        Newey-West lag in decimated samples (default: four cut-off periods); only used with
        ``stderr_method="newey-west"``.
    cond_threshold : float
        Warn when the condition number of the scaled regressor exceeds this (default 1e3).
    processing : {"filtered", "idim"}
        ``"filtered"`` (default): the processing described in the module docstring (same
        Butterworth on position and torque, filtered Coulomb regressor, dead-band, plain
        down-sampling). ``"idim"``: the published IDIM-LS processing of the EMPS benchmark
        (Butterworth on position and force, then parallel ``scipy.signal.decimate`` of the
        force and the regressors; ``cutoff_hz`` default fs/10, ``decimate`` default
        fs/cut-off, no dead-band unless ``deadband`` is given).
    offset : bool
        Estimate a constant torque offset (default True; symmetric Coulomb only: with one
        level per direction the offset is not separable and is reported as 0). False fits
        ``u = J a + b v + Fc sign(v)``.
    nonnegative : bool
        Constrain viscous and Coulomb level(s) to be >= 0 (bounded least squares,
        ``scipy.optimize.lsq_linear``; the message names a coefficient held on its bound).
        Default False: the unconstrained solution, refused by the plausibility checks when
        a level comes out negative (or, forced, listed in the JSON's ``"forced"``).

    Attributes
    ----------
    params_ : dict of str to float
    stderr_ : dict of str to float
    residuals_ : ndarray
        Torque residuals of the samples used [N·m].
    condition_number_ : float
    result_ : DriveFitResult
        Also carries ``success``, ``message`` and ``covariance``.

    Reading a fitted attribute before :meth:`fit` raises
    :class:`~smcdesign.identification.base.NotFittedError`.
    """

    _signals = ("time", "position", "force")
    _options = {
        "coulomb": Choice(("symmetric", "asymmetric")),
        "cutoff_hz": Real(optional=True, unit="Hz"),
        "deadband": Real(strict=False, optional=True, unit="rad/s"),
        "cond_threshold": Real(),
        "stderr_method": Choice(("jackknife", "newey-west")),
        "n_blocks": Integer(3, optional=True),
        "filter_order": Integer(1),
        "decimate": Integer(1, optional=True),
        "hac_lag": Integer(1, optional=True),
        "processing": Choice(("filtered", "idim")),
    }

    def _check_more_options(self) -> None:
        if not isinstance(self.offset, bool) or not isinstance(self.nonnegative, bool):
            raise ValueError("offset and nonnegative must be True or False")
    _extra_fitted = {"condition_number_": "condition_number"}

    def __init__(
        self,
        *,
        cutoff_hz: float | None = None,
        filter_order: int = 4,
        decimate: int | None = None,
        deadband: float | None = None,
        coulomb: str = "symmetric",
        zoh_align: bool | None = None,
        stderr_method: str = "jackknife",
        n_blocks: int | None = None,
        hac_lag: int | None = None,
        cond_threshold: float = 1e3,
        processing: str = "filtered",
        offset: bool = True,
        nonnegative: bool = False,
    ) -> None:
        self.cutoff_hz = cutoff_hz
        self.filter_order = filter_order
        self.decimate = decimate
        self.deadband = deadband
        self.coulomb = coulomb
        self.zoh_align = zoh_align
        self.stderr_method = stderr_method
        self.n_blocks = n_blocks
        self.hac_lag = hac_lag
        self.cond_threshold = cond_threshold
        self.processing = processing
        self.offset = offset
        self.nonnegative = nonnegative

    def fit(self, data: MeasuredData | Mapping[str, ArrayLike], *,
            force: bool = False) -> DriveFit:
        """Fit to ``data`` with signals ``time`` [s], ``position`` [rad], ``force`` [N·m].

        Data and estimate must pass the plausibility checks of
        :mod:`~smcdesign.identification.sanity` (a position that changes, a torque not all
        zero, no value beyond ±1e12; inertia > 0, viscous and Coulomb >= 0), else
        :class:`~smcdesign.errors.FitError` says why; with ``force=True`` each such reason
        is warned instead and listed in ``forced_``.

        Returns
        -------
        self
        """
        from smcdesign.identification import sanity

        guard = sanity.FitGuard("drive fit", force)
        md = guard.before(self, data, sanity.drive_data_problems)
        super().fit(md)
        guard.after(self, sanity.drive_result_problems)
        return self

    def _validate(self, md: MeasuredData) -> None:
        md.check_time("time", min_samples=50)
        dt = np.diff(md["time"])
        T = float(np.median(dt))
        jitter = np.flatnonzero(np.abs(dt - T) > 1e-3 * T)
        if jitter.size:
            i = int(jitter[0]) + 1
            raise DataError(
                f"{md.where('time')}: sampling is not uniform at {md.row(i)} "
                f"(step {dt[i - 1]:.6g} s, median {T:.6g} s); the drive fit filters and "
                "differentiates and needs a constant sample time"
            )

    def _regressors(
        self, md: MeasuredData, deadband: float | None = None
    ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, list[str],
               float, float, int, float]:
        """Time, regressor, force, velocity, acceleration of the samples used; names;
        cut-off, dead-band, decimation and sample time."""
        if self.processing == "idim":
            return self._regressors_idim(md, deadband)
        t = md["time"]
        T = float(np.median(np.diff(t)))
        fs = 1.0 / T
        cutoff = self.cutoff_hz if self.cutoff_hz is not None else min(fs / 20.0, 50.0)
        if cutoff >= 0.5 * fs:
            raise FitError(
                f"cutoff_hz={cutoff:g} must be below the Nyquist frequency {0.5 * fs:g} Hz"
            )
        theta = md["position"]
        u = np.array(md["force"], dtype=float)
        if self.zoh_align is None or self.zoh_align:
            u = np.concatenate([[u[0]], 0.5 * (u[1:] + u[:-1])])
        n_edge = int(math.ceil(2.0 * fs / cutoff))
        if t.size < 4 * n_edge + 20:
            raise DataError(
                f"{md.source}: {t.size} samples are too few for a {cutoff:g} Hz filter at "
                f"{fs:g} Hz (need > {4 * n_edge + 20}); record longer"
            )
        sos = butter(self.filter_order, cutoff, fs=fs, output="sos")
        thf = sosfiltfilt(sos, theta)
        uf = sosfiltfilt(sos, u)
        v = np.gradient(thf, T)
        a = np.gradient(v, T)
        vmax = float(np.max(np.abs(v[n_edge:-n_edge])))
        if vmax == 0:
            raise DataError(f"{md.where('position')}: the drive never moves")
        db = deadband if deadband is not None else (
            self.deadband if self.deadband is not None else 0.1 * vmax)
        # Coulomb regressors at the full rate, passed through the same filter as the torque:
        # the filter smears each torque step at a reversal over its impulse response, so the
        # regressor must be smeared identically
        if self.coulomb == "symmetric":
            coul = [sosfiltfilt(sos, np.sign(v)), np.ones(v.size)]
            names = ["inertia", "viscous", "coulomb", "offset"]
        else:
            coul = [sosfiltfilt(sos, (v > 0).astype(float)),
                    sosfiltfilt(sos, -(v < 0).astype(float))]
            names = ["inertia", "viscous", "coulomb", "coulomb_neg"]
        # exclude the dead-band, widened by one filter period each way (the friction there is
        # presliding / bristle transient, not Coulomb, and the filter spreads it)
        near = (np.abs(v) <= db).astype(float)
        n_smear = int(math.ceil(fs / cutoff))
        near = np.convolve(near, np.ones(2 * n_smear + 1), mode="same") > 0
        k = self.decimate or max(1, int(fs // (10.0 * cutoff)))
        idx = np.arange(n_edge, t.size - n_edge, k)
        idx = idx[~near[idx]]
        vk = v[idx]
        npos, nneg = int(np.sum(vk > 0)), int(np.sum(vk < 0))
        if npos < 10 or nneg < 10:
            raise DataError(
                f"{md.where('position')}: only {npos} samples with v > {db:.3g} and {nneg} "
                f"with v < -{db:.3g} rad/s away from reversals; the drive must move both ways"
            )
        cols = [a[idx], vk, coul[0][idx], coul[1][idx]]
        X = np.column_stack(cols)
        return t[idx], X, uf[idx], vk, a[idx], names, float(cutoff), float(db), k, T

    def _regressors_idim(
        self, md: MeasuredData, deadband: float | None
    ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, list[str],
               float, float, int, float]:
        t = md["time"]
        T = float(np.median(np.diff(t)))
        fs = 1.0 / T
        cutoff = self.cutoff_hz if self.cutoff_hz is not None else fs / 10.0
        if cutoff >= 0.5 * fs:
            raise FitError(
                f"cutoff_hz={cutoff:g} must be below the Nyquist frequency {0.5 * fs:g} Hz"
            )
        k = self.decimate or max(1, int(round(fs / cutoff)))
        u = np.array(md["force"], dtype=float)
        if self.zoh_align:
            u = np.concatenate([[u[0]], 0.5 * (u[1:] + u[:-1])])
        n_edge = int(math.ceil(2.0 * fs / cutoff))
        trim = max(int(math.ceil(n_edge / k)), 10)
        if t.size // k < 2 * trim + 20 or t.size < 4 * n_edge + 20:
            raise DataError(
                f"{md.source}: {t.size} samples are too few for a {cutoff:g} Hz filter and "
                f"decimation by {k} at {fs:g} Hz; record longer"
            )
        b, a_ = butter(self.filter_order, cutoff, fs=fs)
        qf = filtfilt(b, a_, md["position"])
        uf = filtfilt(b, a_, u)
        v = np.gradient(qf, T)
        acc = np.gradient(v, T)
        if self.coulomb == "symmetric":
            coul = [np.sign(v), np.ones(v.size)]
            names = ["inertia", "viscous", "coulomb", "offset"]
        else:
            coul = [(v > 0).astype(float), -(v < 0).astype(float)]
            names = ["inertia", "viscous", "coulomb", "coulomb_neg"]

        def dec(x: FloatArray) -> FloatArray:
            if k == 1:
                return x
            return np.asarray(decimate(x, k, zero_phase=True), dtype=float)

        cols = [dec(acc), dec(v), dec(coul[0]), dec(coul[1])]
        y = dec(uf)
        td = t[::k][: y.size]
        sl = slice(trim, y.size - trim)
        X = np.column_stack(cols)[sl]
        y, td = y[sl], td[sl]
        vk, ak = X[:, 1], X[:, 0]
        if not np.any(vk != 0):
            raise DataError(f"{md.where('position')}: the drive never moves")
        db = (self.deadband if deadband is None else deadband) or 0.0
        keep = np.abs(vk) > db
        X, y, td = X[keep], y[keep], td[keep]
        vk, ak = vk[keep], ak[keep]
        npos, nneg = int(np.sum(vk > 0)), int(np.sum(vk < 0))
        if npos < 10 or nneg < 10:
            raise DataError(
                f"{md.where('position')}: only {npos} samples with v > {db:.3g} and {nneg} "
                f"with v < -{db:.3g} rad/s; the drive must move both ways"
            )
        return td, X, y, vk, ak, names, float(cutoff), float(db), k, T

    def validate(self, data: MeasuredData | Mapping[str, ArrayLike]) -> float:
        """Relative force error [%] 100·‖y − Φθ‖/‖y‖ of the fitted parameters on ``data``.

        ``data`` (signals as for :meth:`fit`, e.g. a cross-test validation record) is
        processed like the fitting record (same filter, decimation and dead-band).
        """
        from smcdesign.identification.data import as_measured

        res: DriveFitResult = self.result_  # type: ignore[assignment]
        md = as_measured(data, self._signals)
        self._validate(md)
        _td, X, y, _v, _a, names, _c, _db, _k, _T = self._regressors(md, res.deadband)
        coef = np.array([res.params[nm] for nm in names])
        return float(100.0 * np.linalg.norm(y - X @ coef) / np.linalg.norm(y))

    def _observed_and_predicted(self, data: MeasuredData) -> tuple[FloatArray, FloatArray]:
        """Processed torque of ``data`` and Φθ of the fitted parameters (for compare())."""
        res: DriveFitResult = self.result_  # type: ignore[assignment]
        _td, X, y, _v, _a, names, _c, _db, _k, _T = self._regressors(data, res.deadband)
        return y, X @ np.array([res.params[nm] for nm in names])

    def _fit(self, md: MeasuredData) -> DriveFitResult:
        td, X, y, vk, ak, names, cutoff, db, k, T = self._regressors(md)
        fs = 1.0 / T
        scale = np.linalg.norm(X, axis=0)
        scale[scale == 0] = 1.0
        Xs = X / scale
        cond = float(np.linalg.cond(Xs))
        if not math.isfinite(cond) or cond > self.cond_threshold:
            warn(
                f"drive fit: the regressor is ill-conditioned (condition number {cond:.3g} > "
                f"{self.cond_threshold:g}); excite more acceleration/velocity variety"
            )
        if not self.offset and self.coulomb == "symmetric":
            X, Xs, scale, names = X[:, :3], Xs[:, :3], scale[:3], names[:3]
            cond = float(np.linalg.cond(Xs))
        theta_s, _rss, rank, _sv = np.linalg.lstsq(Xs, y, rcond=None)
        held: list[str] = []
        if self.nonnegative:
            from scipy.optimize import lsq_linear

            lb = np.full(len(names), -np.inf)
            lb[1:3] = 0.0  # viscous, coulomb (and coulomb_neg: its column is −[v < 0])
            if self.coulomb == "asymmetric":
                lb[3] = 0.0
            if np.any(theta_s < lb):
                bounded = lsq_linear(Xs, y, bounds=(lb, np.full(len(names), np.inf)))
                theta_s = bounded.x
                on = (lb == 0.0) & (theta_s <= 1e-12 * np.max(np.abs(theta_s)))
                theta_s = np.where(on, 0.0, theta_s)
                held = [nm for nm, h in zip(names, on, strict=True) if h]
        coef = theta_s / scale
        pred = X @ coef
        resid = y - pred
        cov: FloatArray | None
        no_stderr = ""
        try:
            if self.stderr_method == "newey-west":
                lag = self.hac_lag or max(1, int(round(4.0 * fs / k / cutoff)))
                cov = newey_west(X, resid, lag)
            else:
                span = float(td[-1] - td[0]) + T
                nb = self.n_blocks or int(min(40, max(8, span * cutoff // 2)))
                blocks = np.minimum(((td - td[0]) / span * nb).astype(np.intp), nb - 1)
                cov = block_jackknife(Xs, y, blocks) / np.outer(scale, scale)
            stderr = stderr_from_covariance(cov, names)
        except np.linalg.LinAlgError as exc:
            cov = None
            no_stderr = f"; no standard errors ({self.stderr_method}: {exc})"
            stderr = {nm: math.inf for nm in names}
        params = {nm: float(c) for nm, c in zip(names, coef, strict=True)}
        if self.coulomb == "asymmetric" or not self.offset:
            params["offset"] = 0.0
        success, message = _status(names, Xs, int(rank), coef, cond)
        if held:
            message += (f"; bounded least squares: {', '.join(held)} held on the bound 0 "
                        "(the unconstrained estimate is negative)")
            warn(f"drive fit: {', '.join(held)} held on the bound 0 (nonnegative=True)")
        metrics = fit_metrics(y, resid)
        return DriveFitResult(
            params=params,
            stderr=stderr,
            condition_number=cond,
            time=td,
            force=y,
            predicted=pred,
            residuals=resid,
            velocity=vk,
            acceleration=ak,
            rmse=metrics["rmse"],
            r2=metrics["r2"],
            n=int(metrics["n"]),
            n_total=int(md["time"].size),
            cutoff_hz=float(cutoff),
            deadband=float(db),
            processing=self.processing,
            decimation=int(k),
            units=_drive_units(md),
            success=success,
            message=message + no_stderr,
            covariance=cov,
        )


def _drive_units(data: MeasuredData) -> dict[str, str]:
    """Unit labels of a drive fit: the SI defaults (screw coordinates) with the data's (a
    units row) put in; ``inertia`` and ``viscous`` follow from them (force·time²/position,
    force·time/position; ``kg`` and ``N·s/m`` for N, s, m)."""
    units = data.unit_labels({"time": "s", "position": "rad", "force": "N·m"})
    f, t, x = units["force"], units["time"], units["position"]
    derived = {("N·m", "s", "rad"): ("kg·m²", "N·m·s/rad"), ("N", "s", "m"): ("kg", "N·s/m")}
    inertia, viscous = derived.get((f, t, x), (f"{f}·{t}²/{x}", f"{f}·{t}/{x}"))
    return {**units, "inertia": inertia, "viscous": viscous}


def _status(names: list[str], Xs: FloatArray, rank: int, coef: FloatArray,
            cond: float) -> tuple[bool, str]:
    """``success`` and ``message`` of the linear least-squares solve.

    ``rank`` is that of the column-scaled regressor ``Xs`` as found by
    ``numpy.linalg.lstsq``; in a rank-deficient case the parameters that are not separable
    are those with a component above 0.1 in the null space (right singular vectors of the
    ``p − rank`` smallest singular values).
    """
    p = len(names)
    if rank < p:
        _u, _s, vt = np.linalg.svd(Xs, full_matrices=False)
        null = np.abs(vt[rank:])
        which = [nm for j, nm in enumerate(names) if np.any(null[:, j] > 0.1)]
        return False, (
            f"rank-deficient regressor (rank {rank} of {p}): {', '.join(which)} not separable "
            "from the other terms; the minimum-norm solution is arbitrary along them"
        )
    if not np.all(np.isfinite(coef)):
        return False, "the least-squares coefficients are not finite"
    return True, f"least squares: full rank {p}, condition number {cond:.3g}"
