"""The argument checks shared by both packages and their command-line tools.

Each check turns a value given by a user (a Python argument, a TOML field, a
command-line option) into the type the library computes with, or raises
:class:`~cforce.errors.InvalidInputError` with a message that names the
argument, its value and what is accepted. Validation happens here, once, at
the boundary: a library function and the command that calls it refuse the
same values with the same message.

Booleans are refused wherever a number is expected: ``True`` is an ``int`` to
Python, but ``pulley_radius = true`` in a TOML file is a mistake, not 1 m.

The size limits (:data:`MAX_ELEMENTS`) stop a request that would allocate or
compute for hours before any work starts; they are far above any real use.
"""

from __future__ import annotations

import math
import numbers

import numpy as np
from numpy.typing import ArrayLike, NDArray

from cforce.errors import InvalidInputError

__all__ = [
    "MAX_ELEMENTS",
    "all_finite",
    "as_depth_metres",
    "at_most",
    "finite_number",
    "nonnegative",
    "positive",
    "positive_int",
]

MAX_ELEMENTS = 10**8
"""Largest number of elements (pixels, grid cells, samples) one request may allocate:
10^8 float64 values are 0.8 GB, more than any real scene, grid or simulation needs."""


def _is_real(value: object) -> bool:
    """A real number that is not a bool: Python and NumPy scalars, 0-d real arrays."""
    if isinstance(value, np.ndarray) and value.ndim == 0:
        return value.dtype.kind in "iuf"
    return isinstance(value, numbers.Real) and not isinstance(value, bool | np.bool_)


#: Arrays up to this size are checked element by element in Python (:func:`all_finite`).
SMALL_ARRAY = 32


def all_finite(values: NDArray) -> bool:
    """``np.all(np.isfinite(values))`` for a float array, and as fast as it can be on a small one.

    A control step checks a few 3-vectors many times; for those, Python's
    ``math.isfinite`` over the elements costs a tenth of NumPy's two calls.
    Larger arrays go to NumPy.
    """
    if values.size <= SMALL_ARRAY:
        return all(map(math.isfinite, values.ravel().tolist()))
    return bool(np.isfinite(values).all())


def finite_number(name: str, value: object, unit: str = "") -> float:
    """``value`` as a float; refused unless a real, finite number (not a bool, not NaN/inf)."""
    suffix = f" ({unit})" if unit else ""
    if not _is_real(value):
        raise InvalidInputError(
            f"{name} must be a number{suffix}, got {value!r}", name=name, value=value
        )
    number = float(value)
    if not math.isfinite(number):
        raise InvalidInputError(
            f"{name} must be finite{suffix}, got {value!r}", name=name, value=value
        )
    return number


def positive(name: str, value: object, unit: str = "", allow_inf: bool = False) -> float:
    """``value`` as a float; refused unless ``> 0`` and finite (or ``inf`` with ``allow_inf``)."""
    if allow_inf and _is_real(value) and float(value) == math.inf:
        return math.inf
    number = finite_number(name, value, unit)
    if not number > 0:
        extra = " or inf" if allow_inf else ""
        suffix = f" ({unit})" if unit else ""
        raise InvalidInputError(
            f"{name} must be a positive finite number{extra}{suffix}, got {value!r}",
            name=name,
            value=value,
        )
    return number


def nonnegative(name: str, value: object, unit: str = "") -> float:
    """``value`` as a float; refused unless finite and ``>= 0``."""
    number = finite_number(name, value, unit)
    if number < 0:
        suffix = f" ({unit})" if unit else ""
        raise InvalidInputError(
            f"{name} must be finite and >= 0{suffix}, got {value!r}", name=name, value=value
        )
    return number


def positive_int(name: str, value: object, limit: int | None = None) -> int:
    """``value`` as an int ``>= 1`` (and ``<= limit`` when given); bools and floats refused."""
    if isinstance(value, bool | np.bool_) or not isinstance(value, numbers.Integral):
        raise InvalidInputError(f"{name} must be an integer, got {value!r}", name=name, value=value)
    number = int(value)
    if number < 1:
        raise InvalidInputError(f"{name} must be >= 1, got {number}", name=name, value=value)
    if limit is not None:
        at_most(name, number, limit)
    return number


def at_most(name: str, value: float, limit: float, why: str = "") -> float:
    """``value`` unless it exceeds ``limit``: a size refused before any work on it starts."""
    if value > limit:
        reason = f" ({why})" if why else ""
        raise InvalidInputError(
            f"{name} = {value:g} exceeds the limit {limit:g}{reason}", name=name, value=value
        )
    return value


def configuration(nq: int, q: object) -> np.ndarray:
    """``q`` as a flat array of ``nq`` finite values (a robot configuration), else
    :class:`InvalidInputError` naming it."""
    qq = np.asarray(q, dtype=float).reshape(-1)
    if qq.size != nq or not np.all(np.isfinite(qq)):
        raise InvalidInputError(
            f"configuration must hold {nq} finite values, got {qq}", name="q", value=qq
        )
    return qq


def _depth_scale(depth_scale: object) -> float | None:
    if depth_scale is None:
        return None
    return positive("depth_scale", depth_scale, "m per unit of the image")


def as_depth_metres(
    depth: ArrayLike,
    shape: tuple[int, int] | None = None,
    depth_scale: float | None = None,
    pixels: NDArray[np.int64] | None = None,
) -> NDArray[np.float64]:
    """An observed depth image as flat float64 metres, checked: the one gate of every image.

    Args:
        depth: depth image ``(H, W)``: camera-frame z in m (``inf`` nothing
            seen, ``NaN`` or ``0`` no valid return), or raw sensor units with
            ``depth_scale``.
        shape: the ``(H, W)`` the image must have (the camera's), if known.
        depth_scale: metres per unit of ``depth`` (``0.001`` for the uint16
            millimetre images of most depth cameras). An integer image must
            give it; the raw value 0 stays "no return".
        pixels: flat indices of the only pixels to convert and check.

    Returns:
        ``(H * W,)`` (or ``(len(pixels),)``) depths in m; ``0`` marks no return.

    Raises:
        InvalidInputError: wrong shape, not real numbers, an integer image
            without ``depth_scale``, a bad ``depth_scale``, or a negative depth
            (its pixel named).
    """
    arr = np.asarray(depth)
    if arr.ndim != 2 or (shape is not None and arr.shape != tuple(shape)):
        want = "2-D (H, W)" if shape is None else f"{tuple(shape)} (H, W), the camera's image"
        raise InvalidInputError(
            f"depth image has shape {arr.shape}, it must be {want}", name="depth"
        )
    scale = _depth_scale(depth_scale)
    kind = arr.dtype.kind
    if kind not in "iuf":
        raise InvalidInputError(
            f"depth image must hold real numbers (m), got dtype {arr.dtype}", name="depth"
        )
    if kind in "iu" and scale is None:
        raise InvalidInputError(
            f"depth image has integer dtype {arr.dtype}: give depth_scale, the metres per "
            "unit (0.001 for millimetres; 0 then means no return), or pass depths in metres "
            "as floats",
            name="depth_scale",
        )
    flat = arr.reshape(-1) if pixels is None else arr.reshape(-1)[pixels]
    obs = np.array(flat, dtype=np.float64)
    if scale is not None:
        obs *= scale
    bad = obs < 0  # NaN compares False
    if bad.any():
        k = int(np.argmax(bad))
        k = k if pixels is None else int(pixels[k])
        width = arr.shape[1]
        raise InvalidInputError(
            f"depth must be >= 0 (m) or NaN/inf; pixel (row {k // width}, col {k % width}) "
            f"holds {arr.reshape(-1)[k]} ({int(bad.sum())} negative pixels)",
            name="depth",
            value=arr.reshape(-1)[k],
        )
    return obs
