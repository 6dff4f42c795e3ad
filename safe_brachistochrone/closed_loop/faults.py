"""Depth-sensor faults, injected into a frame stream, and the watchdog that notices them.

The paper claims its scheme is "able to avoid moving obstacles guaranteeing
safety even if the depth sensor fails" (Section VII): the vision layer may go
blind, and then the passive layer (variable stiffness) must carry safety
alone. This module makes the failures concrete and measurable:

* faults (:class:`Blackout`, :class:`StaleFrames`, :class:`PixelDropout`,
  :class:`HeavyNoise`, :class:`ExtraLatency`), each active on a time window,
  applied to :class:`Frame` objects by :class:`FaultInjector`;
* :class:`PerceptionWatchdog`, which declares the perception *degraded* from
  what a controller can see: the age of the newest frame's capture time, the
  fraction of valid pixels, frames repeated bit for bit (a real depth sensor's
  noise makes two identical frames impossible), and the temporal noise level.

Detection time (what the watchdog guarantees; ``test_faults.py`` checks it):

* frames stop, or arrive stale with a frozen capture time: degraded at the
  latest ``max_age`` after the last good capture, plus one control step;
* frames all invalid, or with more than ``1 - min_valid_fraction`` of their
  pixels invalid: degraded when the first such frame arrives;
* a frozen image re-stamped with fresh times: degraded at the
  ``max_repeats``-th identical frame;
* heavy noise: degraded on the second noisy frame (the noise estimate needs
  two consecutive frames);
* extra latency above ``max_age`` minus the nominal latency and frame period:
  degraded on the first late frame's arrival.

The watchdog stays degraded for ``recovery_time`` after the last bad sign, so a
flickering fault does not make the controller switch back and forth.

Depth convention (as in cforce): metres, camera-frame z; ``inf`` = nothing seen
(a valid, free return); ``NaN`` or ``0`` = no valid return.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field, replace
from enum import StrEnum

import numpy as np

from safe_brachistochrone.errors import InvalidInputError


class BlackoutMode(StrEnum):
    """How a :class:`Blackout` blinds the sensor: no frames (``STOP``) or all-invalid frames."""

    STOP = "stop"
    INVALID = "invalid"


BLACKOUT_MODES = tuple(m.value for m in BlackoutMode)


@dataclass(frozen=True)
class Frame:
    """One depth image as the controller receives it.

    Attributes:
        t_capture: time the scene was imaged, s.
        t_arrival: time the frame reaches the controller, s (``>= t_capture``).
        depth: ``(H, W)`` z-depth in metres (``inf`` free, ``NaN``/``0`` invalid).
    """

    t_capture: float
    t_arrival: float
    depth: np.ndarray


def valid_fraction(depth: np.ndarray) -> float:
    """Fraction of pixels with a valid return (finite positive depth, or ``inf``)."""
    depth = np.asarray(depth)
    if depth.size == 0:
        return 0.0
    valid = ~np.isnan(depth) & (depth > 0)
    return float(np.count_nonzero(valid)) / depth.size


def _check_window(name: str, start: float, duration: float) -> None:
    if not math.isfinite(start) or start < 0:
        raise InvalidInputError(f"{name}.start must be a finite time >= 0 s, got {start!r}")
    if not (duration > 0):
        raise InvalidInputError(
            f"{name}.duration must be > 0 s (inf for the whole run), got {duration!r}"
        )


@dataclass(frozen=True)
class _Windowed:
    start: float = 0.0
    duration: float = math.inf

    def __post_init__(self) -> None:
        _check_window(type(self).__name__, self.start, self.duration)

    def active(self, t: float) -> bool:
        """Whether the fault acts on a frame captured at time ``t`` (s)."""
        return self.start <= t < self.start + self.duration


@dataclass(frozen=True)
class Blackout(_Windowed):
    """The sensor goes blind on ``[start, start + duration)``.

    ``mode=BlackoutMode.STOP`` (or ``"stop"``): no frame arrives at all;
    ``BlackoutMode.INVALID``: frames keep arriving on time but every pixel is
    ``NaN`` (no valid return).
    """

    mode: BlackoutMode = BlackoutMode.STOP

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.mode not in BLACKOUT_MODES:
            raise InvalidInputError(
                f"Blackout.mode must be one of {BLACKOUT_MODES}, got {self.mode!r}"
            )
        object.__setattr__(self, "mode", BlackoutMode(self.mode))


@dataclass(frozen=True)
class StaleFrames(_Windowed):
    """The driver keeps re-sending the last image captured before ``start``.

    With ``restamp=False`` the frames carry their frozen capture time (their
    age grows); with ``restamp=True`` the driver stamps them afresh, so only
    the repeated content betrays them.
    """

    restamp: bool = False


@dataclass(frozen=True)
class PixelDropout(_Windowed):
    """A fraction of the pixels (drawn afresh each frame) returns ``NaN``."""

    fraction: float = 0.2

    def __post_init__(self) -> None:
        super().__post_init__()
        if not 0 <= self.fraction <= 1:
            raise InvalidInputError(
                f"PixelDropout.fraction must lie in [0, 1], got {self.fraction!r}"
            )


@dataclass(frozen=True)
class HeavyNoise(_Windowed):
    """Gaussian depth noise of standard deviation ``sigma_m`` (m) on every finite pixel."""

    sigma_m: float = 0.08

    def __post_init__(self) -> None:
        super().__post_init__()
        if not (self.sigma_m > 0 and math.isfinite(self.sigma_m)):
            raise InvalidInputError(
                f"HeavyNoise.sigma_m must be a positive length in m, got {self.sigma_m!r}"
            )


@dataclass(frozen=True)
class ExtraLatency(_Windowed):
    """Every frame arrives ``delay`` seconds later than it would."""

    delay: float = 0.1

    def __post_init__(self) -> None:
        super().__post_init__()
        if not (self.delay >= 0 and math.isfinite(self.delay)):
            raise InvalidInputError(
                f"ExtraLatency.delay must be a finite delay >= 0 s, got {self.delay!r}"
            )


Fault = Blackout | StaleFrames | PixelDropout | HeavyNoise | ExtraLatency

#: The faults of the fault study by name; each starts at ``start`` seconds.
FAULT_NAMES = (
    "none",
    "blackout",
    "blackout_invalid",
    "stale",
    "stale_restamped",
    "dropout20",
    "noise",
    "latency100ms",
)


def named_fault(name: str, start: float = 0.0) -> tuple[Fault, ...]:
    """The faults called ``name`` (one of :data:`FAULT_NAMES`), active from ``start`` s on."""
    table: dict[str, tuple[Fault, ...]] = {
        "none": (),
        "blackout": (Blackout(start=start, mode=BlackoutMode.STOP),),
        "blackout_invalid": (Blackout(start=start, mode=BlackoutMode.INVALID),),
        "stale": (StaleFrames(start=start),),
        "stale_restamped": (StaleFrames(start=start, restamp=True),),
        "dropout20": (PixelDropout(start=start, fraction=0.2),),
        "noise": (HeavyNoise(start=start, sigma_m=0.08),),
        "latency100ms": (ExtraLatency(start=start, delay=0.1),),
    }
    if name not in table:
        raise InvalidInputError(f"unknown fault {name!r}; known: {', '.join(FAULT_NAMES)}")
    return table[name]


class FaultInjector:
    """Applies faults to frames, in capture order.

    ``apply(frame)`` returns the frame as the faulty sensor delivers it, or
    ``None`` when no frame is delivered. Random pixel drops and noise draw
    from the seeded ``rng``.
    """

    def __init__(self, faults: Iterable[Fault] = (), rng: np.random.Generator | int | None = 0):
        self.faults: tuple[Fault, ...] = tuple(faults)
        for f in self.faults:
            if not isinstance(f, Blackout | StaleFrames | PixelDropout | HeavyNoise | ExtraLatency):
                raise InvalidInputError(f"not a fault: {f!r}")
        self.rng = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
        self._last_good: Frame | None = None

    def apply(self, frame: Frame) -> Frame | None:
        t = frame.t_capture
        out = frame
        stale = next((f for f in self.faults if isinstance(f, StaleFrames) and f.active(t)), None)
        if stale is not None and self._last_good is not None:
            frozen = self._last_good
            if stale.restamp:
                out = replace(frozen, t_capture=frame.t_capture, t_arrival=frame.t_arrival)
            else:
                out = replace(frozen, t_arrival=frame.t_arrival)
        else:
            self._last_good = frame
        for f in self.faults:
            if not f.active(t):
                continue
            if isinstance(f, Blackout):
                if f.mode is BlackoutMode.STOP:
                    return None
                out = replace(out, depth=np.full_like(out.depth, np.nan, dtype=float))
            elif isinstance(f, PixelDropout):
                depth = np.array(out.depth, dtype=float, copy=True)
                depth[self.rng.random(depth.shape) < f.fraction] = np.nan
                out = replace(out, depth=depth)
            elif isinstance(f, HeavyNoise):
                depth = np.array(out.depth, dtype=float, copy=True)
                finite = np.isfinite(depth)
                depth[finite] += self.rng.normal(0.0, f.sigma_m, np.count_nonzero(finite))
                depth[finite & (depth <= 0)] = np.nan  # a return behind the lens is no return
                out = replace(out, depth=depth)
            elif isinstance(f, ExtraLatency):
                out = replace(out, t_arrival=out.t_arrival + f.delay)
        return out


@dataclass(frozen=True)
class PerceptionHealth:
    """What the watchdog says at a time ``t``.

    Attributes:
        ok: perception trusted.
        reasons: why not (``"stale"``, ``"invalid"``, ``"frozen"``, ``"noisy"``), empty when ok.
        age: ``t`` minus the newest capture time seen, s (``inf`` before any frame).
        valid_fraction: of the newest frame (``nan`` before any frame).
        noise_m: the latest temporal noise estimate, m (``nan`` until two frames).
    """

    ok: bool
    reasons: tuple[str, ...]
    age: float
    valid_fraction: float
    noise_m: float


@dataclass
class PerceptionWatchdog:
    """Decides from frame timestamps and contents whether perception can be trusted.

    Attributes:
        max_age: largest accepted ``t - t_capture`` of the newest frame, s.
            Nominal: latency + one frame period (about 0.03 + 0.033 s at 30 Hz).
        min_valid_fraction: smallest accepted fraction of valid pixels.
        max_repeats: this many bit-identical frames in a row mean a frozen image.
        max_noise_m: largest accepted temporal noise, m: the median over
            pixels finite in two consecutive frames of ``|d_k - d_(k-1)|``,
            divided by ``0.6745 sqrt(2)`` (the standard deviation of Gaussian
            noise from the median absolute difference). The person moves on a
            minority of pixels, so the median sees the noise only.
        recovery_time: how long perception stays degraded after the last bad sign, s.
        startup_grace: before this time no frame is not yet a fault, s.
    """

    max_age: float = 0.1
    min_valid_fraction: float = 0.9
    max_repeats: int = 3
    max_noise_m: float = 0.03
    recovery_time: float = 0.2
    startup_grace: float = 0.1
    _t_capture: float = field(default=-math.inf, init=False, repr=False)
    _valid: float = field(default=math.nan, init=False, repr=False)
    _repeats: int = field(default=0, init=False, repr=False)
    _previous: np.ndarray | None = field(default=None, init=False, repr=False)
    _noise: float = field(default=math.nan, init=False, repr=False)
    _bad_until: float = field(default=-math.inf, init=False, repr=False)
    _content_reasons: tuple[str, ...] = field(default=(), init=False, repr=False)
    _degraded_since: float | None = field(default=None, init=False, repr=False)
    first_detection: float | None = field(default=None, init=False)

    def __post_init__(self) -> None:
        if not self.max_age > 0:
            raise InvalidInputError(f"max_age must be > 0 s, got {self.max_age!r}")
        if not 0 <= self.min_valid_fraction <= 1:
            raise InvalidInputError(
                f"min_valid_fraction must lie in [0, 1], got {self.min_valid_fraction!r}"
            )
        if self.max_repeats < 2:
            raise InvalidInputError(f"max_repeats must be >= 2, got {self.max_repeats!r}")

    def receive(self, frame: Frame) -> None:
        """Take in a frame at its arrival time."""
        t = frame.t_arrival
        reasons: list[str] = []
        self._t_capture = max(self._t_capture, frame.t_capture)
        self._valid = valid_fraction(frame.depth)
        if self._valid < self.min_valid_fraction:
            reasons.append("invalid")
        depth = np.asarray(frame.depth)
        if self._previous is not None and self._previous.shape == depth.shape:
            if np.array_equal(self._previous, depth, equal_nan=True):
                self._repeats += 1
            else:
                self._repeats = 1
            both = np.isfinite(self._previous) & np.isfinite(depth)
            if np.count_nonzero(both) >= 16:
                mad = float(np.median(np.abs(depth[both] - self._previous[both])))
                self._noise = mad / (0.6745 * math.sqrt(2.0))
            else:
                self._noise = math.nan
        else:
            self._repeats = 1
        if self._repeats >= self.max_repeats:
            reasons.append("frozen")
        if math.isfinite(self._noise) and self._noise > self.max_noise_m:
            reasons.append("noisy")
        self._previous = depth
        self._content_reasons = tuple(reasons)
        if reasons:
            self._bad_until = t + self.recovery_time

    def health(self, t: float) -> PerceptionHealth:
        """The verdict at time ``t`` (s)."""
        age = t - self._t_capture
        reasons = list(self._content_reasons) if t < self._bad_until else []
        if age > self.max_age and (t > self.startup_grace or math.isfinite(self._t_capture)):
            reasons.append("stale")
            self._bad_until = max(self._bad_until, t + self.recovery_time)
        elif t < self._bad_until and not reasons:
            reasons.append("recovering")
        ok = not reasons
        if not ok and self.first_detection is None:
            self.first_detection = t
        return PerceptionHealth(ok, tuple(reasons), age, self._valid, self._noise)


def first_fault_start(faults: Sequence[Fault]) -> float | None:
    """The earliest start time among ``faults`` (s), ``None`` if there are none."""
    return min((f.start for f in faults), default=None)
