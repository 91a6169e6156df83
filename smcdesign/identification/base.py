"""Estimator base (scikit-learn contract) and the common part of every fit result.

:class:`Estimator`
    ``__init__`` only stores the options (no validation, no copies); :meth:`Estimator.fit`
    validates the options (declared once per class in ``_options``) and the data, fits,
    sets ``params_``, ``stderr_``, ``residuals_`` and ``result_`` (plus the class's extra
    fitted attributes) and returns ``self``. Reading a fitted attribute before ``fit``
    raises :class:`NotFittedError` (see :func:`check_is_fitted`); a refit first discards
    the attributes of the previous fit, so a fit that raises leaves none behind.

:class:`FitResult`
    ``success``, ``message`` and ``covariance`` shared by :class:`StaticFrictionResult`,
    :class:`DynamicFrictionResult` and :class:`DriveFitResult`; ``covariance`` is in the
    order of :attr:`FitResult.param_names` (the keys of ``stderr``). Derived from them, as
    lmfit reports: :attr:`FitResult.correlation` and :attr:`FitResult.quality` (NRMSE fit
    %, RMSE, Ljung-Box whiteness of the residuals), all in the fit JSON.

:meth:`Estimator.compare` evaluates a fitted estimator on another record (validation) and
returns the same :class:`~smcdesign.identification.uncertainty.FitQuality`.
"""

from __future__ import annotations

import inspect
import io
import numbers
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, ClassVar, TypeVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from smcdesign._core.io import atomic_write_bytes
from smcdesign._core.validate import real
from smcdesign.identification.data import MeasuredData, as_measured
from smcdesign.identification.uncertainty import (
    FitQuality,
    correlation_from_covariance,
    fit_quality,
)

__all__ = [
    "NotFittedError",
    "check_is_fitted",
    "Estimator",
    "FitResult",
    "Integer",
    "Real",
    "Choice",
    "FitQuality",
]

FloatArray = NDArray[np.float64]
_E = TypeVar("_E", bound="Estimator")


class NotFittedError(AttributeError, ValueError):
    """A fitted attribute (``params_``, ``result_`` ...) was used before ``fit``.

    Derives from ``AttributeError`` (so ``hasattr(est, "params_")`` is False before the
    fit) and ``ValueError`` (like scikit-learn's).
    """


def check_is_fitted(estimator: Estimator, attributes: tuple[str, ...] | None = None) -> None:
    """Raise :class:`NotFittedError` unless ``estimator`` has been fitted.

    ``attributes`` defaults to the estimator's fitted attributes (``params_`` ...).
    """
    names = attributes or type(estimator)._fitted_attributes()
    missing = [n for n in names if n not in vars(estimator)]
    if missing:
        raise NotFittedError(_not_fitted_message(estimator, missing[0]))


def _not_fitted_message(estimator: object, name: str) -> str:
    cls = type(estimator).__name__
    return f"{cls} is not fitted yet: call fit(data) before using {name}"


# ---------------------------------------------------------------------------------------
# option rules
# ---------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Integer:
    """An integer option ``>= minimum`` (``None`` allowed when ``optional``)."""

    minimum: int
    optional: bool = False
    note: str = ""

    def check(self, name: str, value: object) -> None:
        if value is None and self.optional:
            return
        if (not isinstance(value, numbers.Integral) or isinstance(value, (bool, np.bool_))
                or value < self.minimum):
            raise ValueError(
                f"{name} must be an integer >= {self.minimum}{self.note}, got {value!r}"
            )


@dataclass(frozen=True)
class Real:
    """A finite real option ``> minimum`` (``>=`` unless ``strict``), ``None`` if optional."""

    minimum: float = 0.0
    strict: bool = True
    optional: bool = False
    unit: str | None = None

    def check(self, name: str, value: object) -> None:
        if value is None and self.optional:
            return
        real(name, value, self.unit, minimum=self.minimum, strict=self.strict)


@dataclass(frozen=True)
class Choice:
    """A string option, one of ``choices``."""

    choices: tuple[str, ...]

    def check(self, name: str, value: object) -> None:
        if not isinstance(value, str) or value not in self.choices:
            allowed = " or ".join(repr(c) for c in self.choices)
            raise ValueError(f"{name} must be {allowed}, got {value!r}")


# ---------------------------------------------------------------------------------------
# estimator
# ---------------------------------------------------------------------------------------
class Estimator:
    """Base of the identification estimators (scikit-learn style).

    Subclasses set

    * ``_signals`` — the signal names :meth:`fit` needs from the data;
    * ``_options`` — option name → rule (:class:`Integer`, :class:`Real`, :class:`Choice`),
      checked in order by :meth:`fit`; rules that involve several options or other types go
      in :meth:`_check_more_options`;
    * ``_extra_fitted`` — extra fitted attribute → field of the result it copies;

    and implement :meth:`_fit` (and optionally :meth:`_validate`).
    """

    _signals: ClassVar[tuple[str, ...]] = ()
    _options: ClassVar[Mapping[str, Integer | Real | Choice]] = {}
    _extra_fitted: ClassVar[Mapping[str, str]] = {}
    _FITTED: ClassVar[tuple[str, ...]] = ("params_", "stderr_", "residuals_", "result_")

    # -- scikit-learn contract ------------------------------------------------------------
    @classmethod
    def _param_names(cls) -> tuple[str, ...]:
        sig = inspect.signature(cls.__init__)
        return tuple(n for n, p in sig.parameters.items()
                     if n != "self" and p.kind not in (p.VAR_POSITIONAL, p.VAR_KEYWORD))

    def get_params(self) -> dict[str, Any]:
        """The options as given to ``__init__`` (the stored objects, not copies)."""
        return {n: getattr(self, n) for n in self._param_names()}

    def __repr__(self) -> str:
        args = ", ".join(f"{k}={v!r}" for k, v in self.get_params().items())
        return f"{type(self).__name__}({args})"

    @classmethod
    def _fitted_attributes(cls) -> tuple[str, ...]:
        return cls._FITTED + tuple(cls._extra_fitted)

    def __getattr__(self, name: str) -> Any:
        # only called when normal lookup fails: a fitted attribute before fit
        if name in type(self)._fitted_attributes():
            raise NotFittedError(_not_fitted_message(self, name))
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")

    # -- fitting ----------------------------------------------------------------------------
    def fit(self: _E, data: MeasuredData | Mapping[str, ArrayLike]) -> _E:
        """Validate the options and ``data``, fit, set the fitted attributes; return self."""
        for name in self._fitted_attributes():
            self.__dict__.pop(name, None)
        self._check_options()
        md = as_measured(data, self._signals)
        self._validate(md)
        result = self._fit(md)
        self.params_ = result.params
        self.stderr_ = result.stderr
        self.residuals_ = result.residuals
        for attr, field in self._extra_fitted.items():
            value = getattr(result, field)
            setattr(self, attr, dict(value) if isinstance(value, Mapping) else value)
        self.result_ = result
        return self

    def _check_options(self) -> None:
        for name, rule in self._options.items():
            rule.check(name, getattr(self, name))
        self._check_more_options()

    def _check_more_options(self) -> None:
        """Checks beyond the per-option rules (override)."""

    def _validate(self, data: MeasuredData) -> None:
        """Checks of the data beyond what :func:`as_measured` does (override)."""

    def _fit(self, data: MeasuredData) -> FitResult:  # pragma: no cover - abstract
        raise NotImplementedError

    # -- validation ---------------------------------------------------------------------
    def compare(self, data: MeasuredData | Mapping[str, ArrayLike], *,
                lags: int | None = None) -> FitQuality:
        """Goodness of the fitted model on ``data`` (e.g. a validation record).

        ``data`` has the signals :meth:`fit` needs; the model's output is predicted from
        them with the fitted parameters and compared with the measured one, processed as in
        the fit. Returns the same metrics as :attr:`FitResult.quality`: NRMSE fit %, RMSE
        and the Ljung-Box whiteness of the residuals (``lags`` default ``min(10, n // 5)``).

        Raises
        ------
        NotFittedError
            Before :meth:`fit`.
        DataError
            Missing or non-finite signals.
        NotImplementedError
            For an estimator that cannot predict its output on new data.
        """
        check_is_fitted(self)
        if type(self)._observed_and_predicted is Estimator._observed_and_predicted:
            self._observed_and_predicted(MeasuredData({"none": np.zeros(1)}))  # raises
        md = as_measured(data, self._signals)
        self._validate(md)
        y, predicted = self._observed_and_predicted(md)
        y = np.asarray(y, dtype=float)
        return fit_quality(y, y - np.asarray(predicted, dtype=float), lags)

    def _observed_and_predicted(self, data: MeasuredData) -> tuple[FloatArray, FloatArray]:
        """Measured output and the fitted model's prediction of it on ``data`` (override)."""
        raise NotImplementedError(
            f"{type(self).__name__} cannot predict its output on new data (no compare())"
        )


# ---------------------------------------------------------------------------------------
# result
# ---------------------------------------------------------------------------------------
@dataclass(frozen=True, kw_only=True)
class FitResult:
    """Solver outcome and covariance, common to every fit result.

    Attributes
    ----------
    success : bool
        Whether the solver reached its convergence criterion (no iteration limit, no
        early stop, finite values). What exactly is checked is described by each result.
    message : str
        One line: how the solver ended (and why it failed when ``success`` is False).
    covariance : ndarray or None
        Covariance of the estimate in the order of :attr:`param_names` (read-only);
        ``inf`` marks entries the data do not determine; ``None`` when no estimate of it
        could be formed.
    """

    success: bool = True
    message: str = ""
    covariance: FloatArray | None = None

    #: Name of the field holding the measured output the ``residuals`` refer to
    #: (``"force"``, ``"position"``); without it, ``predicted + residuals`` if the result
    #: has ``predicted``, else no :attr:`quality`.
    OUTPUT: ClassVar[str | None] = None

    if TYPE_CHECKING:  # fields of every subclass (declared there, in their order)
        params: Any
        stderr: Mapping[str, float]
        residuals: FloatArray

        def save(self, path: str | Path) -> Path: ...
        def plot(self, path: str | Path | None = None) -> Any: ...
        def to_dict(self) -> dict[str, Any]: ...

    def __post_init__(self) -> None:
        object.__setattr__(self, "success", bool(self.success))
        object.__setattr__(self, "message", str(self.message))
        if self.covariance is not None:
            cov = np.array(self.covariance, dtype=float)
            p = len(self.param_names)
            if cov.shape != (p, p):
                raise ValueError(
                    f"covariance must be {p}×{p} (param_names {self.param_names}), got shape "
                    f"{cov.shape}"
                )
            cov.setflags(write=False)
            object.__setattr__(self, "covariance", cov)

    @property
    def param_names(self) -> tuple[str, ...]:
        """Names of the estimated parameters: the keys of ``stderr``, in order."""
        return tuple(self.stderr)

    @property
    def correlation(self) -> FloatArray | None:
        """Correlation matrix of the estimate (order :attr:`param_names`), from
        ``covariance``; NaN where a variance is infinite or 0; ``None`` without covariance.
        |ρ| near 1 marks parameters the data cannot separate."""
        if self.covariance is None:
            return None
        return correlation_from_covariance(self.covariance)

    def observed(self) -> FloatArray | None:
        """The measured output the residuals refer to (see :attr:`OUTPUT`), or ``None``."""
        if self.OUTPUT is not None:
            return np.asarray(getattr(self, self.OUTPUT), dtype=float)
        predicted = getattr(self, "predicted", None)
        if predicted is None:
            return None
        return np.asarray(predicted, dtype=float) + np.asarray(self.residuals, dtype=float)

    @property
    def quality(self) -> FitQuality | None:
        """NRMSE fit %, RMSE and Ljung-Box whiteness of the residuals (in sample order,
        lags ``min(10, n // 5)``); ``None`` when the measured output is unknown."""
        y = self.observed()
        if y is None:
            return None
        return fit_quality(y, np.asarray(self.residuals, dtype=float))

    def save_with_plot(
        self, path: str | Path, plot: str | Path | None = None,
        *, dpi: int = 110,
    ) -> tuple[Path, Path | None]:
        """Write the fit JSON (:meth:`save`) to ``path`` and, if given, :meth:`plot` to ``plot``.

        The plot is rendered first (format from the suffix of ``plot``: png, pdf, svg ...),
        so a plotting failure writes nothing; both files are written atomically.

        Returns
        -------
        (Path, Path or None)
            The JSON file and the plot file.

        Raises
        ------
        ValueError
            ``plot`` has no suffix or one matplotlib cannot write (message names the file).
        """
        image = None
        if plot is not None:
            fmt = Path(plot).suffix.lstrip(".").lower()
            if not fmt:
                raise ValueError(f"{plot}: a plot file needs a suffix such as .png or .pdf")
            buf = io.BytesIO()
            try:
                self.plot().savefig(buf, format=fmt, dpi=dpi)
            except ValueError as exc:
                raise ValueError(f"{plot}: {exc}") from None
            image = buf.getvalue()
        out = self.save(path)
        if plot is None or image is None:
            return out, None
        return out, atomic_write_bytes(plot, image)

    def _status_dict(self) -> dict[str, Any]:
        """The ``success``, ``message``, ``covariance``, ``correlation`` and ``quality``
        entries of the fit JSON.

        ``covariance`` and ``correlation`` are nested lists in the order of the ``stderr``
        keys (non-finite entries ``None``) or ``None``; ``quality`` is
        :meth:`FitQuality.to_dict` (``fit_percent``, ``rmse``, ``n``, ``whiteness``) or
        ``None``.
        """
        def nested(m: FloatArray | None) -> list[list[float | None]] | None:
            if m is None:
                return None
            return [[float(x) if np.isfinite(x) else None for x in row] for row in m]

        quality = self.quality
        return {"success": self.success, "message": self.message,
                "covariance": nested(self.covariance), "correlation": nested(self.correlation),
                "quality": None if quality is None else quality.to_dict()}
