"""Reference trajectories with analytic derivatives.

Every reference maps time ``t`` (s) to a position command ``r`` together with its first and
second time derivatives, evaluated in closed form (no numerical differentiation), so that
controllers needing feed-forward terms ``r_dot`` and ``r_ddot`` get exact values.

Positions are in SI units: metres for a linear axis, radians for a rotary one.  The unit is
written ``m`` below; read ``rad`` for a rotary axis (velocities in m/s or rad/s, accelerations
in m/s^2 or rad/s^2).

All references are immutable (frozen dataclasses), validated on construction, and can be
serialised to plain dictionaries (``to_dict``) and rebuilt from them (``reference_from_dict``)
so that a TOML or JSON study configuration can describe them, e.g.::

    [reference]
    kind = "sine"
    amplitude = 1e-6        # m
    frequency_hz = 2.0      # Hz
    mode = "one_minus_cos"

Classes
-------
Reference
    Abstract base class: ``evaluate``, ``__call__``, ``to_dict``, ``from_dict``.
Step
    Ideal (discontinuous) step.
Sine
    Sinusoid switched on at ``t0``, either a plain sine or a ``(1 - cos)`` start from rest.
SCurve
    Smooth point-to-point move (quintic or 7th-order polynomial).
Sequence
    Piecewise concatenation of references, each evaluated in its own local time.

The classes know no sample time. Where one is used, :func:`check_sampling` refuses a
reference with a frequency at or above the Nyquist frequency 1/(2T) of the loop
(:meth:`smcdesign.sim.ClosedLoop.run` calls it, and refuses references whose value is not a
physical position).
"""

from __future__ import annotations

import math
import numbers
from abc import ABC, abstractmethod
from collections.abc import Mapping
from collections.abc import Sequence as AbcSequence
from dataclasses import MISSING, dataclass, fields
from types import MappingProxyType
from typing import Any, ClassVar, Final, Literal, TypeVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from smcdesign._core.validate import positive, real

__all__ = [
    "Reference",
    "Step",
    "Sine",
    "SCurve",
    "Sequence",
    "SineMode",
    "SCurveOrder",
    "reference_from_dict",
    "check_sampling",
    "is_immutable",
]

FloatArray = NDArray[np.float64]
#: Waveform choices of ``Sine.mode``.
SineMode = Literal["sine", "one_minus_cos"]
#: Polynomial orders of ``SCurve.order``.
SCurveOrder = Literal[5, 7]
_R = TypeVar("_R", bound="Reference")

_SINE_MODES: Final = ("sine", "one_minus_cos")
_SCURVE_ORDERS: Final = (5, 7)


# --------------------------------------------------------------------------------------------
# validation helpers
# --------------------------------------------------------------------------------------------
def _finite_real(owner: str, name: str, value: object, unit: str) -> float:
    """Return ``value`` as a float, raising ``ValueError`` unless it is a finite real number."""
    return real(name, value, unit, owner=owner, unit_suffix=True)


def _positive_real(owner: str, name: str, value: object, unit: str) -> float:
    return positive(name, value, unit, owner=owner, unit_suffix=True)


def _time_array(t: ArrayLike) -> FloatArray:
    """Convert ``t`` (s) to a float array and check that every entry is finite."""
    arr = np.asarray(t, dtype=np.float64)
    flat = arr.reshape(-1)
    bad = np.flatnonzero(~np.isfinite(flat))
    if bad.size:
        i = int(bad[0])
        raise ValueError(f"t must be finite (s); got t[{i}] = {float(flat[i])!r} (flattened index)")
    return arr


def _check_keys(
    kind: str, d: Mapping[str, Any], allowed: AbcSequence[str], required: AbcSequence[str]
) -> None:
    unknown = sorted(set(d) - set(allowed) - {"kind"})
    if unknown:
        raise ValueError(
            f"unknown key(s) {unknown} for reference kind {kind!r}; allowed keys: "
            f"{['kind', *allowed]}"
        )
    missing = [k for k in required if k not in d]
    if missing:
        raise ValueError(f"missing required key(s) {missing} for reference kind {kind!r}")


# --------------------------------------------------------------------------------------------
# base class
# --------------------------------------------------------------------------------------------
class Reference(ABC):
    """Abstract reference trajectory ``r(t)`` with analytic derivatives.

    Subclasses implement ``_evaluate`` on a validated float array; the public methods handle
    conversion, shapes and serialisation.
    """

    kind: ClassVar[str]

    @abstractmethod
    def _evaluate(self, t: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Evaluate on a finite float array ``t`` (s); return arrays of the same shape."""

    def evaluate(self, t: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Evaluate position, velocity and acceleration.

        Parameters
        ----------
        t : float or array_like of float
            Time(s) in s, scalar or 1-D (any shape is accepted and preserved). Must be finite.

        Returns
        -------
        r : ndarray
            Position command in m (rad for rotary axes), same shape as ``t``.
        r_dot : ndarray
            Velocity in m/s, same shape as ``t``.
        r_ddot : ndarray
            Acceleration in m/s^2, same shape as ``t``.

        Raises
        ------
        ValueError
            If ``t`` contains a non-finite value.
        """
        tt = _time_array(t)
        r, rd, rdd = self._evaluate(tt)
        return (
            np.asarray(r, dtype=np.float64).reshape(tt.shape),
            np.asarray(rd, dtype=np.float64).reshape(tt.shape),
            np.asarray(rdd, dtype=np.float64).reshape(tt.shape),
        )

    def __call__(self, t: ArrayLike) -> FloatArray:
        """Position command only.

        Parameters
        ----------
        t : float or array_like of float
            Time(s) in s.

        Returns
        -------
        ndarray
            Position in m, same shape as ``t``.
        """
        return self.evaluate(t)[0]

    def frequencies(self) -> tuple[tuple[str, float], ...]:
        """The frequencies [Hz] of the reference's periodic parts, each with the field that
        sets it (``("frequency_hz", 2.0)``; ``"segments[1].frequency_hz"`` in a
        :class:`Sequence`). Empty for non-periodic references."""
        return ()

    def to_dict(self) -> dict[str, Any]:
        """Plain-Python description (JSON/TOML friendly) including a ``"kind"`` key."""
        out: dict[str, Any] = {"kind": self.kind}
        for f in fields(self):  # type: ignore[arg-type]
            out[f.name] = getattr(self, f.name)
        return out

    @classmethod
    def _from_fields(cls: type[_R], d: Mapping[str, Any]) -> _R:
        """Build an instance from a mapping of field values (``"kind"`` already checked)."""
        names = [f.name for f in fields(cls)]  # type: ignore[arg-type]
        required = [
            f.name
            for f in fields(cls)  # type: ignore[arg-type]
            if f.default is MISSING and f.default_factory is MISSING
        ]
        _check_keys(cls.kind, d, names, required)
        return cls(**{k: d[k] for k in names if k in d})

    @classmethod
    def from_dict(cls: type[_R], d: Mapping[str, Any]) -> _R:
        """Rebuild a reference from ``to_dict`` output.

        Parameters
        ----------
        d : mapping
            Dictionary with a ``"kind"`` key and the constructor fields (SI units). When called
            on a concrete subclass (e.g. ``Sine.from_dict``) the ``"kind"`` key may be omitted
            but, if present, must match the subclass.

        Returns
        -------
        Reference
            Instance of ``cls`` (or of the class selected by ``"kind"`` for ``Reference``).

        Raises
        ------
        ValueError
            On an unknown kind, unknown or missing keys, invalid values, or a kind that does
            not match ``cls``.
        """
        if not isinstance(d, Mapping):
            raise ValueError(f"reference description must be a mapping, got {type(d).__name__}")
        if cls is Reference or "kind" in d:
            ref = reference_from_dict(d)
        else:
            ref = cls._from_fields(d)
        if not isinstance(ref, cls):
            raise ValueError(
                f"{cls.__name__}.from_dict got kind {d.get('kind')!r}, which builds a "
                f"{type(ref).__name__}"
            )
        return ref


# --------------------------------------------------------------------------------------------
# concrete references
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Step(Reference):
    """Step ``r(t) = initial + amplitude * H(t - t0)``, ideal or shaped.

    **Ideal** (``rise_time = 0``, the default): right-continuous, ``r(t0) = initial +
    amplitude``. It is discontinuous, so its derivatives (Dirac impulses at ``t0``) are not
    representable; ``r_dot`` and ``r_ddot`` are returned as zero everywhere.

    **Shaped** (``rise_time > 0``): the command rises along the quintic
    ``s(τ) = 10τ³ − 15τ⁴ + 6τ⁵``, ``τ = (t − t0)/rise_time`` clipped to [0, 1] (the
    :class:`SCurve` of order 5 with ``duration = rise_time``): position, velocity and
    acceleration are continuous (C2), with analytic derivatives, the full step reached at
    ``t0 + rise_time`` and a peak velocity ``15/8 · amplitude / rise_time``.

    Parameters
    ----------
    amplitude : float
        Step size in m (may be negative). Must be finite.
    t0 : float, default 0.0
        Step instant (start of the rise) in s. Must be finite.
    initial : float, default 0.0
        Position before the step in m. Must be finite.
    rise_time : float, default 0.0
        Time from 0 % to 100 % of the step in s (>= 0); 0 = ideal step.

    Examples
    --------
    >>> r, rd, rdd = Step(1e-6, t0=0.1, rise_time=0.02).evaluate([0.1, 0.11, 0.12])
    >>> [round(float(x) * 1e6, 6) for x in r]
    [0.0, 0.5, 1.0]
    """

    kind: ClassVar[str] = "step"

    amplitude: float
    t0: float = 0.0
    initial: float = 0.0
    rise_time: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(
            self, "amplitude", _finite_real("Step", "amplitude", self.amplitude, "m")
        )
        object.__setattr__(self, "t0", _finite_real("Step", "t0", self.t0, "s"))
        object.__setattr__(self, "initial", _finite_real("Step", "initial", self.initial, "m"))
        rt = _finite_real("Step", "rise_time", self.rise_time, "s")
        if rt < 0:
            raise ValueError(f"Step.rise_time must be >= 0 [s] (0 = ideal step), got {rt!r}")
        object.__setattr__(self, "rise_time", rt)

    def _evaluate(self, t: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        if self.rise_time > 0:
            return SCurve(self.amplitude, self.rise_time, t0=self.t0, initial=self.initial,
                          order=5)._evaluate(t)
        r = np.where(t >= self.t0, self.initial + self.amplitude, self.initial)
        zero = np.zeros_like(t)
        return r, zero, zero.copy()


@dataclass(frozen=True)
class Sine(Reference):
    """Sinusoidal command switched on at ``t0``.

    With ``w = 2*pi*frequency_hz`` and ``theta = w*(t - t0) + phase``:

    ``mode="sine"``
        ``r = offset + amplitude * sin(theta)`` for ``t >= t0``.  ``amplitude`` is the
        **peak** (zero-to-peak) value: ``r`` spans ``offset +- |amplitude|``, i.e. a
        peak-to-peak excursion of ``2*|amplitude|``.
    ``mode="one_minus_cos"``
        ``r = offset + amplitude * (1 - cos(theta)) / 2`` for ``t >= t0``.  ``amplitude`` is
        the **peak-to-peak** value: ``r`` oscillates between ``offset`` and
        ``offset + amplitude``.  With ``phase = 0`` it starts from rest at ``offset`` with zero
        velocity, and position, velocity and acceleration are continuous at ``t0`` except for
        an acceleration jump of ``amplitude * w**2 / 2``.

    For ``t < t0`` the oscillating term is zero in both modes: ``r = offset``,
    ``r_dot = r_ddot = 0``.  Hence in ``"sine"`` mode the velocity jumps at ``t0`` by
    ``amplitude * w * cos(phase)`` (and the position by ``amplitude * sin(phase)``); in
    ``"one_minus_cos"`` mode the position jumps by ``amplitude * (1 - cos(phase)) / 2``.

    The paper's tracking test, a "1 um, 2 Hz sinusoidal command", is
    ``Sine(1e-6, 2.0)`` read as 1 um peak, or ``Sine(1e-6, 2.0, mode="one_minus_cos")`` read as
    1 um peak-to-peak starting from rest.

    Parameters
    ----------
    amplitude : float
        Peak value (``"sine"``) or peak-to-peak value (``"one_minus_cos"``) in m. Finite; may
        be negative (inverts the waveform).
    frequency_hz : float
        Frequency in Hz. Must be finite and > 0.
    t0 : float, default 0.0
        Switch-on instant in s. Must be finite.
    offset : float, default 0.0
        Constant position added everywhere, in m. Must be finite.
    phase : float, default 0.0
        Phase at ``t0`` in rad. Must be finite.
    mode : {"sine", "one_minus_cos"}, default "sine"
        Waveform, see above.
    """

    kind: ClassVar[str] = "sine"

    amplitude: float
    frequency_hz: float
    t0: float = 0.0
    offset: float = 0.0
    phase: float = 0.0
    mode: SineMode = "sine"

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "amplitude", _finite_real("Sine", "amplitude", self.amplitude, "m"))
        set_(self, "frequency_hz", _positive_real("Sine", "frequency_hz", self.frequency_hz, "Hz"))
        set_(self, "t0", _finite_real("Sine", "t0", self.t0, "s"))
        set_(self, "offset", _finite_real("Sine", "offset", self.offset, "m"))
        set_(self, "phase", _finite_real("Sine", "phase", self.phase, "rad"))
        if not isinstance(self.mode, str) or self.mode not in _SINE_MODES:
            raise ValueError(
                f"Sine.mode must be one of {list(_SINE_MODES)} (dimensionless), got {self.mode!r}"
            )

    @property
    def omega(self) -> float:
        """Angular frequency ``2*pi*frequency_hz`` in rad/s."""
        return 2.0 * math.pi * self.frequency_hz

    def frequencies(self) -> tuple[tuple[str, float], ...]:
        """``(("frequency_hz", frequency_hz),)``."""
        return (("frequency_hz", self.frequency_hz),)

    def _evaluate(self, t: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        w = self.omega
        on = t >= self.t0
        theta = w * (t - self.t0) + self.phase
        s, c = np.sin(theta), np.cos(theta)
        a = self.amplitude
        if self.mode == "sine":
            r = a * s
            rd = a * w * c
            rdd = -a * w * w * s
        else:  # one_minus_cos
            r = 0.5 * a * (1.0 - c)
            rd = 0.5 * a * w * s
            rdd = 0.5 * a * w * w * c
        return (
            self.offset + np.where(on, r, 0.0),
            np.where(on, rd, 0.0),
            np.where(on, rdd, 0.0),
        )


@dataclass(frozen=True)
class SCurve(Reference):
    """Smooth point-to-point move from ``initial`` to ``initial + amplitude``.

    With ``tau = clip((t - t0) / duration, 0, 1)``, ``r = initial + amplitude * s(tau)`` where

    * ``order=5`` (quintic): ``s = 10 tau^3 - 15 tau^4 + 6 tau^5``; zero velocity and
      acceleration at both ends; peak velocity ``15/8 * amplitude / duration`` and peak
      acceleration ``10/sqrt(3) * amplitude / duration**2``.
    * ``order=7``: ``s = 35 tau^4 - 84 tau^5 + 70 tau^6 - 20 tau^7``; additionally zero jerk at
      both ends; peak velocity ``35/16 * amplitude / duration``.

    ``r = initial`` before ``t0`` and ``initial + amplitude`` after ``t0 + duration``;
    position, velocity and acceleration are continuous everywhere.

    Parameters
    ----------
    amplitude : float
        Move length in m (may be negative). Must be finite.
    duration : float
        Move duration in s. Must be finite and > 0.
    t0 : float, default 0.0
        Start of the move in s. Must be finite.
    initial : float, default 0.0
        Start position in m. Must be finite.
    order : {5, 7}, default 5
        Polynomial order.
    """

    kind: ClassVar[str] = "scurve"

    amplitude: float
    duration: float
    t0: float = 0.0
    initial: float = 0.0
    order: SCurveOrder = 5

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "amplitude", _finite_real("SCurve", "amplitude", self.amplitude, "m"))
        set_(self, "duration", _positive_real("SCurve", "duration", self.duration, "s"))
        set_(self, "t0", _finite_real("SCurve", "t0", self.t0, "s"))
        set_(self, "initial", _finite_real("SCurve", "initial", self.initial, "m"))
        if (
            isinstance(self.order, bool)
            or not isinstance(self.order, numbers.Integral)
            or int(self.order) not in _SCURVE_ORDERS
        ):
            raise ValueError(
                f"SCurve.order must be one of {list(_SCURVE_ORDERS)} (polynomial order, "
                f"dimensionless), got {self.order!r}"
            )
        set_(self, "order", int(self.order))

    def _evaluate(self, t: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        T = self.duration
        # Exactly 1 from t0 + T on, so that the end state is reproduced without rounding.
        x = np.where(t >= self.t0 + T, 1.0, np.clip((t - self.t0) / T, 0.0, 1.0))
        if self.order == 5:
            s = x**3 * (10.0 + x * (-15.0 + 6.0 * x))
            ds = x**2 * (30.0 + x * (-60.0 + 30.0 * x))
            dds = x * (60.0 + x * (-180.0 + 120.0 * x))
        else:
            s = x**4 * (35.0 + x * (-84.0 + x * (70.0 - 20.0 * x)))
            ds = x**3 * (140.0 + x * (-420.0 + x * (420.0 - 140.0 * x)))
            dds = x**2 * (420.0 + x * (-1680.0 + x * (2100.0 - 840.0 * x)))
        a = self.amplitude
        # ds and dds vanish at x = 0 and x = 1, so clipping already gives zero outside.
        return self.initial + a * s, a * ds / T, a * dds / (T * T)


@dataclass(frozen=True)
class Sequence(Reference):
    """Piecewise concatenation of references.

    ``segments`` is a list of ``(start, reference)`` pairs with strictly increasing ``start``
    times.  Piece ``i`` is *active* on ``[start_i, start_{i+1})``; the first piece is also
    active before ``start_0`` and the last one after its start.  The active piece is evaluated
    in its own **local time** ``t - start_i``, so a piece's own ``t0`` is a delay measured from
    the start of its segment (e.g. ``(1.0, Step(1e-6, t0=0.2))`` steps at ``t = 1.2 s``).

    Nothing is summed and no continuity is enforced: at each switching instant the command jumps
    to whatever the new piece gives at its local time 0, so give each piece an
    ``initial``/``offset`` equal to where the previous piece ends if a continuous command is
    wanted.

    Parameters
    ----------
    segments : sequence of (float, Reference)
        Pieces as ``(start, reference)``, start times in s, finite and strictly increasing.
        At least one piece. Stored as a tuple of tuples.
    """

    kind: ClassVar[str] = "sequence"

    segments: AbcSequence[tuple[float, Reference]]

    def __post_init__(self) -> None:
        segs = self.segments
        if isinstance(segs, str | bytes | Mapping) or not isinstance(segs, AbcSequence):
            raise ValueError(
                "Sequence.segments must be a sequence of (start [s], Reference) pairs, "
                f"got {type(segs).__name__}"
            )
        if len(segs) == 0:
            raise ValueError("Sequence.segments must contain at least one piece, got 0")
        out: list[tuple[float, Reference]] = []
        for i, item in enumerate(segs):
            if not isinstance(item, tuple | list) or len(item) != 2:
                raise ValueError(
                    f"Sequence.segments[{i}] must be a (start [s], Reference) pair, got {item!r}"
                )
            start = _finite_real("Sequence", f"segments[{i}].start", item[0], "s")
            ref = item[1]
            if not isinstance(ref, Reference):
                raise ValueError(
                    f"Sequence.segments[{i}] reference must be a Reference, "
                    f"got {type(ref).__name__}"
                )
            if out and start <= out[-1][0]:
                raise ValueError(
                    f"Sequence.segments start times must be strictly increasing; "
                    f"segments[{i}].start = {start!r} s <= segments[{i - 1}].start = "
                    f"{out[-1][0]!r} s"
                )
            out.append((start, ref))
        object.__setattr__(self, "segments", tuple(out))

    def frequencies(self) -> tuple[tuple[str, float], ...]:
        """The pieces' frequencies, named ``segments[i].<field>``."""
        return tuple((f"segments[{i}].{name}", f) for i, (_, ref) in enumerate(self.segments)
                     for name, f in ref.frequencies())

    @property
    def starts(self) -> FloatArray:
        """Start times of the pieces in s."""
        return np.array([s for s, _ in self.segments], dtype=np.float64)

    def _evaluate(self, t: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        flat = t.reshape(-1)
        idx = np.searchsorted(self.starts, flat, side="right") - 1
        idx = np.maximum(idx, 0)
        r = np.empty_like(flat)
        rd = np.empty_like(flat)
        rdd = np.empty_like(flat)
        for i, (start, ref) in enumerate(self.segments):
            mask = idx == i
            if mask.any():
                r[mask], rd[mask], rdd[mask] = ref.evaluate(flat[mask] - start)
        return r.reshape(t.shape), rd.reshape(t.shape), rdd.reshape(t.shape)

    def to_dict(self) -> dict[str, Any]:
        """``{"kind": "sequence", "segments": [{"start": s, "reference": {...}}, ...]}``."""
        return {
            "kind": self.kind,
            "segments": [{"start": s, "reference": ref.to_dict()} for s, ref in self.segments],
        }

    @classmethod
    def _from_fields(cls, d: Mapping[str, Any]) -> Sequence:
        _check_keys(cls.kind, d, ["segments"], ["segments"])
        raw = d["segments"]
        if isinstance(raw, str | bytes | Mapping) or not isinstance(raw, AbcSequence):
            raise ValueError(
                f"sequence 'segments' must be a list of pieces, got {type(raw).__name__}"
            )
        pieces: list[tuple[float, Reference]] = []
        for i, item in enumerate(raw):
            if isinstance(item, Mapping):
                unknown = sorted(set(item) - {"start", "reference"})
                missing = sorted({"start", "reference"} - set(item))
                if unknown or missing:
                    raise ValueError(
                        f"sequence segments[{i}] must have exactly the keys 'start' and "
                        f"'reference'; unknown {unknown}, missing {missing}"
                    )
                start, sub = item["start"], item["reference"]
            elif isinstance(item, tuple | list) and len(item) == 2:
                start, sub = item
            else:
                raise ValueError(
                    f"sequence segments[{i}] must be {{'start': ..., 'reference': {{...}}}} "
                    f"or [start, {{...}}], got {item!r}"
                )
            if not isinstance(sub, Mapping):
                raise ValueError(
                    f"sequence segments[{i}] reference must be a mapping, got {type(sub).__name__}"
                )
            pieces.append((start, reference_from_dict(sub)))
        return cls(pieces)


_KINDS: Final[Mapping[str, type[Reference]]] = MappingProxyType(
    {cls.kind: cls for cls in (Step, Sine, SCurve, Sequence)}
)


def reference_from_dict(d: Mapping[str, Any]) -> Reference:
    """Build a reference from a plain dictionary (inverse of ``Reference.to_dict``).

    Parameters
    ----------
    d : mapping
        Must contain ``"kind"`` (one of ``"step"``, ``"sine"``, ``"scurve"``, ``"sequence"``)
        and the constructor fields of that class in SI units (m, s, Hz, rad). Unknown keys are
        rejected.

    Returns
    -------
    Reference
        The described reference.

    Raises
    ------
    ValueError
        On a missing or unknown ``"kind"``, unknown or missing keys, or invalid values.
    """
    if not isinstance(d, Mapping):
        raise ValueError(f"reference description must be a mapping, got {type(d).__name__}")
    if "kind" not in d:
        raise ValueError(f"reference description needs a 'kind' key, one of {sorted(_KINDS)}")
    kind = d["kind"]
    if not isinstance(kind, str) or kind not in _KINDS:
        raise ValueError(f"unknown reference kind {kind!r}; expected one of {sorted(_KINDS)}")
    return _KINDS[kind]._from_fields(d)


def is_immutable(reference: Any) -> bool:
    """Whether ``reference`` is one of this module's frozen references (exactly
    :class:`Step`, :class:`Sine`, :class:`SCurve`, or a :class:`Sequence` of them), whose
    samples are a pure function of the times: an engine may keep the checked samples of such
    an object for its next run. Subclasses and other objects with ``evaluate`` are not (they
    may hold mutable state)."""
    kind = type(reference)
    if kind is Sequence:
        return all(is_immutable(ref) for _, ref in reference.segments)
    return kind in (Step, Sine, SCurve)


def check_sampling(reference: Any, T: float) -> None:
    """Refuse a reference that a loop of sample period ``T`` [s] cannot represent.

    Raises ``ValueError`` naming the field when a frequency of ``reference``
    (:meth:`Reference.frequencies`; for another object with ``evaluate``, its
    ``frequency_hz`` attribute if any) is at or above the Nyquist frequency 1/(2T): sampled at
    T it would alias to another frequency (at 1 GHz and 5 kHz, to one the loop does follow).
    """
    nyquist = 0.5 / float(T)
    if isinstance(reference, Reference):
        freqs: tuple[tuple[str, float], ...] = reference.frequencies()
    else:
        f = getattr(reference, "frequency_hz", None)
        freqs = (("frequency_hz", float(f)),) if isinstance(f, numbers.Real) else ()
    label = getattr(reference, "kind", type(reference).__name__)
    for name, f in freqs:
        if not f < nyquist:
            raise ValueError(
                f"reference ({label}) {name} = {f:.6g} Hz is at or above the Nyquist frequency "
                f"1/(2T) = {nyquist:.6g} Hz of the loop (T = {float(T):.6g} s): sampled, it "
                "would alias; use a frequency below it"
            )
