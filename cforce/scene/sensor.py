"""A depth-sensor model applied to a clean rendered depth image.

The paper's sensor is a PMD time-of-flight camera (Section II-A). A clean
image from :func:`cforce.render_depth` is turned into what such a sensor
delivers, in this order, every effect optional:

1. **Depth noise** growing with distance: Gaussian with standard deviation
   ``sigma(z) = noise_a + noise_b z^2`` (m). The quadratic growth is the
   usual model of triangulating (stereo, structured light) sensors, whose
   error scales with ``z^2 / (f b)``; Nguyen, Izadi and Lovell ("Modeling
   Kinect sensor noise for improved 3D reconstruction and tracking",
   3DIMPVT 2012) fit ``0.0012 + 0.0019 (z - 0.4)^2`` m to a Kinect. A noisy
   value that falls to ``<= 0`` is reported as ``NaN``.
2. **Quantisation** to a step ``quantisation`` (m): ``round(z / q) q``.
3. **Dropouts**: each pixel independently becomes ``NaN`` (no valid return)
   with probability ``dropout_rate``, whatever it showed.
4. **Latency**: :meth:`DepthSensor.observe` delivers at time ``t`` the frame
   captured at the latest capture time ``<= t - latency`` (s).

Pixels that see nothing (``inf``) stay ``inf`` through noise and quantisation.
All randomness comes from one seeded :class:`numpy.random.Generator`.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from cforce.checks import as_depth_metres
from cforce.errors import InvalidInputError


@dataclass
class DepthSensor:
    """Noise, quantisation, dropouts and latency of a depth camera; all off by default.

    Args:
        noise_a: constant part of the depth noise standard deviation (m).
        noise_b: quadratic part (1/m): ``sigma = noise_a + noise_b z^2``.
        dropout_rate: probability in ``[0, 1]`` that a pixel reads ``NaN``.
        quantisation: depth step (m); 0 for none.
        latency: delay (s) between capture and delivery, ``>= 0``.
        seed: seed of the random generator (or a ``numpy.random.Generator``).
    """

    noise_a: float = 0.0
    noise_b: float = 0.0
    dropout_rate: float = 0.0
    quantisation: float = 0.0
    latency: float = 0.0
    seed: int | np.random.Generator | None = 0
    rng: np.random.Generator = field(init=False, repr=False)

    def __post_init__(self) -> None:
        for name in ("noise_a", "noise_b", "quantisation", "latency"):
            v = getattr(self, name)
            if isinstance(v, bool) or not (
                isinstance(v, int | float) and math.isfinite(v) and v >= 0
            ):
                raise InvalidInputError(
                    f"sensor {name} must be a finite number >= 0, got {v!r}", name=name, value=v
                )
        r = self.dropout_rate
        if isinstance(r, bool) or not (isinstance(r, int | float) and 0.0 <= r <= 1.0):
            raise InvalidInputError(
                f"sensor dropout_rate must lie in [0, 1], got {r!r}", name="dropout_rate", value=r
            )
        self.rng = np.random.default_rng(self.seed)
        self._frames: deque[tuple[float, NDArray[np.float64]]] = deque()

    @classmethod
    def typical_tof(cls, seed: int | None = 0) -> DepthSensor:
        """Figures of the order of a 2009 ToF camera such as the PMD 19k (chosen, not measured):
        1 cm noise at 1 m rising to about 3.3 cm at 2 m, 1 mm steps, 1 % dropouts, 40 ms latency."""
        return cls(0.0025, 0.0075, 0.01, 0.001, 0.04, seed)

    def noise_sigma(self, depth: ArrayLike) -> NDArray[np.float64]:
        """Standard deviation (m) of the depth noise at depth ``depth`` (m)."""
        z = np.asarray(depth, dtype=float)
        return self.noise_a + self.noise_b * z * z

    def measure(self, depth: ArrayLike) -> NDArray[np.float64]:
        """One noisy frame from a clean depth image ``(H, W)`` (m, float); no latency.

        ``inf`` pixels stay ``inf`` (except dropouts), ``NaN`` pixels stay
        ``NaN``; negative clean depths and integer images are refused
        (:func:`cforce.checks.as_depth_metres`).
        """
        z = as_depth_metres(depth).reshape(np.shape(depth))
        seen = np.isfinite(z)
        if self.noise_a > 0 or self.noise_b > 0:
            noise = self.rng.standard_normal(z.shape)
            z[seen] += self.noise_sigma(z[seen]) * noise[seen]
            z[seen & (z <= 0)] = np.nan
        if self.quantisation > 0:
            z[seen] = np.round(z[seen] / self.quantisation) * self.quantisation
        if self.dropout_rate > 0:
            z[self.rng.random(z.shape) < self.dropout_rate] = np.nan
        return z

    def observe(self, t: float, depth: ArrayLike) -> NDArray[np.float64] | None:
        """Capture the clean image ``depth`` at time ``t`` (s); return the frame due at ``t``.

        The returned frame is the one captured at the latest capture time
        ``<= t - latency``, or ``None`` while no frame is old enough yet.
        Capture times must not decrease.
        """
        t = float(t)
        if self._frames and t < self._frames[-1][0]:
            raise InvalidInputError(
                f"capture time {t} s precedes the previous capture {self._frames[-1][0]} s"
            )
        self._frames.append((t, self.measure(depth)))
        due = t - self.latency
        delivered = None
        # Drop frames superseded by a newer frame that is also due.
        while len(self._frames) >= 2 and self._frames[1][0] <= due + 1e-12:
            self._frames.popleft()
        if self._frames[0][0] <= due + 1e-12:
            delivered = self._frames[0][1]
        return delivered

    def reset(self, seed: int | np.random.Generator | None = None) -> None:
        """Forget buffered frames; reseed (with ``seed``, or the original seed)."""
        self._frames.clear()
        self.rng = np.random.default_rng(self.seed if seed is None else seed)


__all__ = ["DepthSensor"]
