"""The arm's depth intervals at the last configuration asked, cast once per camera frame.

A frame's processing asks for the arm's dense ``(near, far)`` depth images at
the frame's capture configuration twice: the self-filter
(:func:`cforce.scene.self_filtering.self_filter`) and the memory of what the
arm hides (:meth:`~safe_brachistochrone.closed_loop.perception.DepthPipeline.c_obstacle`).
:class:`LastIntervals` casts the arm once and hands the same (read-only) images
to the second caller.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from cforce.geometry.armdepth import ArmDepth


class LastIntervals(ArmDepth):
    """An :class:`~cforce.geometry.armdepth.ArmDepth` that remembers its last :meth:`intervals`.

    The images returned are read-only (a caller that wants to change them copies);
    a configuration equal bit for bit to the last one gets the same arrays.
    """

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self._key: bytes | None = None
        self._images: tuple[NDArray[np.float64], NDArray[np.float64]] | None = None
        self.casts = 0

    def intervals(self, q: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Dense ``(near, far)`` depth images of the arm at ``q`` (rad), m: see ``ArmDepth``."""
        qq = np.asarray(q, dtype=float)
        key = qq.tobytes()
        if key != self._key or self._images is None:
            near, far = super().intervals(qq)
            near.flags.writeable = False
            far.flags.writeable = False
            self._images, self._key = (near, far), key
            self.casts += 1
        return self._images
