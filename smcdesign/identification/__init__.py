"""Identification of LuGre friction and drive parameters from measured data.

* :mod:`~smcdesign.identification.data` — load CSV / NPZ / MATLAB data with named columns
  (``name``, ``matrix[k]``, ``struct.field``), a units row, sniffed delimiter and decimal
  separator, scaling by signal or column name, and validation (:class:`MeasuredData`,
  :func:`load_data`).
* :class:`StaticFrictionFit` — Stribeck map (Fc, Fs, vs, σ2, per side) by constrained
  (optionally Huber-robust) least squares with cvxpy, vs profiled.
* :class:`DynamicFrictionFit` — σ0, σ1 by output-error multiple shooting with IPOPT.
* :class:`DriveFit` — inertia, viscous, Coulomb, offset by filtered linear least squares.

The estimators follow the scikit-learn contract of :mod:`~smcdesign.identification.base`
(options in ``__init__``, ``fit(data)`` returns self and sets ``params_``, ``stderr_``,
``residuals_``, ``result_``; :class:`NotFittedError` before that); every result is a
:class:`FitResult` with ``success``, ``message``, ``covariance``, ``correlation`` and
``quality`` (:class:`FitQuality`: NRMSE fit %, RMSE, Ljung-Box whiteness); ``compare(data)``
on an estimator gives the same metrics on a validation record.
:mod:`~smcdesign.identification.uncertainty` holds the covariance, bootstrap and jackknife
helpers.
"""

from smcdesign.identification._common import IdentificationWarning
from smcdesign.identification.base import FitQuality, FitResult, NotFittedError
from smcdesign.identification.data import MeasuredData, as_measured, load_data
from smcdesign.identification.drive import DriveFit, DriveFitResult
from smcdesign.identification.dynamic import (
    DynamicFrictionFit,
    DynamicFrictionResult,
    initial_guess,
)
from smcdesign.identification.static import (
    StaticFrictionFit,
    StaticFrictionParams,
    StaticFrictionResult,
)

__all__ = [
    "MeasuredData",
    "load_data",
    "as_measured",
    "StaticFrictionFit",
    "StaticFrictionParams",
    "StaticFrictionResult",
    "DynamicFrictionFit",
    "DynamicFrictionResult",
    "initial_guess",
    "DriveFit",
    "DriveFitResult",
    "IdentificationWarning",
    "FitResult",
    "FitQuality",
    "NotFittedError",
]
