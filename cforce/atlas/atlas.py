"""The manipulator depth atlas: ``M_dm(q)`` for every cell of a C-space grid (paper, Sec. II-A).

For each grid cell centre ``q`` the atlas holds, on every pixel the arm covers,
the arm's *far-side* depth (``M_dm(q)(x, y)``, the farthest depth of the arm
along the pixel's ray) and its *near-side* depth, computed from the collision
shapes: exactly by ray casting for primitives, conservatively by rasterising
for meshes (:mod:`cforce.geometry.armdepth`, :mod:`cforce.geometry.mesh`). The paper
notes that "the M_dm data set can be computed off-line whenever the relative
position between manipulator and camera is fixed": the atlas is built once and
cached on disk.

Layout
------
The arm is split into **layers**: the collision shapes whose placement depends
on the same set of joint coordinates (for a serial 3-dof arm: the fixed base,
the turret that moves with ``q0``, the upper arm with ``(q0, q1)`` and the
forearm with ``(q0, q1, q2)``). A layer is stored over the sub-grid of the axes
it depends on only, so the upper arm of a 32^3 grid is cast 32^2 times, not
32^3. This is exact, not an approximation: Eq. 2 asks whether *some* pixel has
``max_shapes far >= O - eps``, which is true exactly when it holds for some
layer, so the grid's C-obstacle is the OR of the layers' C-obstacles broadcast
over the axes they ignore; likewise the minimum of ``O - M_far`` over pixels is
the minimum over layers. :meth:`ManipulatorDepthAtlas.far_map` rebuilds the
merged per-pixel maximum for one cell (the paper's ``M_dm(q)``).

Each layer is sparse by pixel, in two layouts:

* **cell-major CSR** (stored): ``indptr`` (one segment per sub-cell), then per
  entry the pixel index (``uint16`` when the image has at most 65,536 pixels,
  else ``uint32``), the far depth and the near depth, each quantised to
  ``uint16``. Used by the local query, :func:`cforce.cobstacle.depth_map.depth_clearance`
  and the naive check.
* **pixel-major** (derived when first needed, not stored): the entries sorted
  by pixel and, within a pixel, by decreasing far depth, as one sorted key
  ``pixel * 2^16 + (65535 - far_level)``. For an observed depth ``O`` the cells
  with ``M_far >= O - eps`` are a prefix of the pixel's segment, found by one
  vectorised ``searchsorted`` for the whole image (:mod:`cforce.cobstacle.depth_map`).

Depth quantisation: ``depth = base + level * unit`` with ``base = 0`` and
``unit = 0.1 mm``, enlarged automatically when the arm can reach deeper than
6.5 m from the camera (:func:`cforce.geometry.armdepth.arm_depth_bound`; see
:attr:`ManipulatorDepthAtlas.unit`). Far depths are rounded **up** and near depths
**down**, so the stored arm is the exact one thickened by less than one unit
along the ray on each side: quantisation can add a false alarm within 0.1 mm
of contact, never a miss. Stored size: 6 bytes per (cell, pixel) entry (plus 8
bytes per sub-cell for ``indptr``); in memory the pixel-major copy and the
entries' cell indices add 8 bytes per entry, the per-cell summaries of
:mod:`cforce.atlas.cellpath` about 180 bytes per sub-cell.
:attr:`ManipulatorDepthAtlas.nbytes` and ``bytes_per_cell`` report the stored
size: for the default scene (32^3 cells, 160 x 120 pixels) 5.6 million entries,
34 MB, 1,042 bytes per cell (``cforce bench``).

The layers live in :mod:`cforce.atlas.layer`, their ray casting in
:mod:`cforce.atlas.build`, the file format and the cache folder in
:mod:`cforce.atlas.cache`, the cache key in :mod:`cforce.atlas.key`.
"""

from __future__ import annotations

import os
import warnings
from collections.abc import Sequence
from functools import cached_property
from pathlib import Path

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from cforce.atlas.build import build_layers
from cforce.atlas.cache import (
    CACHE_ENV,
    StoredAtlas,
    cache_path,
    decode_arrays,
    default_cache_dir,
    read_arrays,
    write_atlas,
)
from cforce.atlas.cellpath import cell_summary
from cforce.atlas.key import atlas_key, check_grid_within_limits
from cforce.atlas.layer import MAX_LEVEL, AtlasLayer, PixelMajor, check_layers
from cforce.errors import CacheError, InvalidInputError
from cforce.geometry.armdepth import ArmDepth
from cforce.geometry.camera import PinholeCamera
from cforce.grid import CGrid

__all__ = [
    "CACHE_ENV",
    "MAX_LEVEL",
    "AtlasLayer",
    "ManipulatorDepthAtlas",
    "PixelMajor",
    "default_cache_dir",
]


class ManipulatorDepthAtlas:
    """``M_dm(q)`` (far and near depth of the arm on each pixel) for every cell of a grid.

    Build with :meth:`build` (cached on disk), or :meth:`load` a saved file.
    See the module docstring for the layout and the quantisation.

    Attributes:
        grid: the C-space grid.
        image_shape: ``(height, width)`` of the camera's image, pixels.
        layers: the :class:`AtlasLayer` objects.
        base: depth of level 0, m.
        unit: depth of one level, m.
        key: the cache key (hex SHA-256 of model, geometry, camera and grid).
        build_time_s: wall time of the build, s (NaN when loaded from disk).
    """

    def __init__(
        self,
        grid: CGrid,
        image_shape: tuple[int, int],
        layers: Sequence[AtlasLayer],
        base: float,
        unit: float,
        key: str,
        build_time_s: float = float("nan"),
    ) -> None:
        self.grid = grid
        self.image_shape = (int(image_shape[0]), int(image_shape[1]))
        self.layers = tuple(layers)
        self.base = float(base)
        self.unit = float(unit)
        self.key = str(key)
        self.build_time_s = float(build_time_s)
        self.arm_depth = None  # an ArmDepth when built in this process (used by self_filter)
        check_layers(self.grid, self.image_shape, self.layers, self.base, self.unit)
        self._pack()

    def _pack(self) -> None:
        """Put the layers' entry arrays end to end in shared buffers (the layers keep views),
        so that the local query gathers the entries of all layers in one indexing."""
        self._buffers: dict[str, NDArray] = {}
        for name in ("pixel", "far", "near"):
            parts = [getattr(layer, name) for layer in self.layers]
            if len(parts) == 1:
                self._buffers[name] = parts[0]
                continue
            dtype = parts[0].dtype if parts else np.uint16
            buffer = np.concatenate(parts) if parts else np.zeros(0, dtype=dtype)
            start = 0
            for layer in self.layers:
                object.__setattr__(layer, name, buffer[start : start + layer.n_entries])
                start += layer.n_entries
            self._buffers[name] = buffer

    @property
    def entry_arrays(self) -> tuple[NDArray, NDArray]:
        """``(pixel, far)`` of all layers end to end, layer after layer (cell-major)."""
        return self._buffers["pixel"], self._buffers["far"]

    @cached_property
    def pair_tables(self) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.int64]]:
        """``(strides, offsets, indptr)`` indexing every (layer, sub-cell) pair globally.

        The pair id of full-grid multi-indices ``cells`` (``(M, N)``) in layer
        ``l`` is ``(cells @ strides)[:, l] + offsets[l]``; pair ``p`` owns the
        entries ``indptr[p]:indptr[p + 1]`` of :attr:`entry_arrays`.
        """
        n = self.grid.ndim
        strides = np.zeros((n, len(self.layers)), dtype=np.int64)
        offsets = np.zeros(len(self.layers), dtype=np.int64)
        parts = []
        pairs = entries = 0
        for l, layer in enumerate(self.layers):
            step = 1
            for a, size in zip(reversed(layer.axes), reversed(layer.shape), strict=True):
                strides[a, l] = step
                step *= size
            offsets[l] = pairs
            parts.append(layer.indptr[:-1] + entries)
            pairs += layer.n_sub
            entries += layer.n_entries
        parts.append(np.array([entries], dtype=np.int64))
        return strides, offsets, np.concatenate(parts)

    # ------------------------------------------------------------------ sizes
    @property
    def n_pixels(self) -> int:
        """Number of pixels of the image."""
        return self.image_shape[0] * self.image_shape[1]

    @property
    def n_entries(self) -> int:
        """Stored (sub-cell, pixel) pairs over all layers."""
        return sum(layer.n_entries for layer in self.layers)

    @property
    def nbytes(self) -> int:
        """Bytes of the stored arrays (what :meth:`save` writes, before zip overhead)."""
        return sum(layer.nbytes for layer in self.layers)

    @property
    def bytes_per_cell(self) -> float:
        """Stored bytes per grid cell."""
        return self.nbytes / self.grid.n_cells

    def __repr__(self) -> str:
        return (
            f"ManipulatorDepthAtlas(grid={self.grid!r}, image_shape={self.image_shape}, "
            f"layers={len(self.layers)}, entries={self.n_entries}, bytes={self.nbytes})"
        )

    def prepare(self) -> ManipulatorDepthAtlas:
        """Build now the layouts the queries otherwise build on first use, and return self.

        The pixel-major sort, the covered-pixel lists and the per-cell summaries
        of :mod:`cforce.atlas.cellpath` take about a second for a 32^3 grid: call this
        before a control loop so that no frame pays it.
        """
        for layer in self.layers:
            layer.by_pixel  # noqa: B018 - cached properties, built here
            layer.covered_pixels  # noqa: B018
            cell_summary(layer, self.image_shape[1])
        _ = self.pair_tables
        return self

    # ------------------------------------------------------------ depth values
    def depth_of(self, level: NDArray) -> NDArray[np.float64]:
        """Depth in metres of quantised ``level`` values: ``base + level * unit`` (float64)."""
        return self.base + np.asarray(level, dtype=np.float64) * self.unit

    def far_map(self, cell: int | Sequence[int]) -> NDArray[np.float64]:
        """``M_dm(q)`` of one cell: the arm's far depth per pixel, shape ``image_shape``, m.

        ``-inf`` where the arm covers no pixel. ``cell`` is a flat index or a multi-index.
        """
        return self._map(cell, far=True)

    def near_map(self, cell: int | Sequence[int]) -> NDArray[np.float64]:
        """The arm's near depth per pixel for one cell, ``image_shape``, m; ``+inf`` off the arm."""
        return self._map(cell, far=False)

    def _map(self, cell: int | Sequence[int], far: bool) -> NDArray[np.float64]:
        flat = np.asarray(cell, dtype=np.int64).reshape(-1)
        if flat.size == 1:
            if not 0 <= int(flat[0]) < self.grid.n_cells:
                raise InvalidInputError(
                    f"cell {int(flat[0])} outside 0..{self.grid.n_cells - 1}",
                    name="cell",
                    value=cell,
                )
            multi = np.array(np.unravel_index(int(flat[0]), self.grid.shape)).reshape(1, -1)
        elif flat.size == self.grid.ndim:
            if np.any(flat < 0) or np.any(flat >= np.array(self.grid.shape)):
                raise InvalidInputError(
                    f"cell {tuple(flat)} outside grid shape {self.grid.shape}",
                    name="cell",
                    value=cell,
                )
            multi = flat.reshape(1, -1)
        else:
            raise InvalidInputError(
                f"cell must be a flat index or {self.grid.ndim} indices, got {cell!r}"
            )
        out = np.full(self.n_pixels, -np.inf if far else np.inf)
        for layer in self.layers:
            s = int(layer.sub_index(multi)[0])
            lo, hi = int(layer.indptr[s]), int(layer.indptr[s + 1])
            pix = layer.pixel[lo:hi].astype(np.int64)
            if far:
                out[pix] = np.maximum(out[pix], self.depth_of(layer.far[lo:hi]))
            else:
                out[pix] = np.minimum(out[pix], self.depth_of(layer.near[lo:hi]))
        return out.reshape(self.image_shape)

    # ------------------------------------------------------------------ build
    @classmethod
    def build(
        cls,
        model: pin.Model,
        collision_model: pin.GeometryModel,
        cam,
        grid: CGrid,
        progress: bool = False,
        cache_dir: str | os.PathLike | None | bool = None,
    ) -> ManipulatorDepthAtlas:
        """Build (or read from the cache) the atlas of ``model`` seen by ``cam`` over ``grid``.

        Args:
            model: Pinocchio model of revolute, unbounded revolute (URDF
                ``continuous``) and prismatic joints; ``grid.ndim == nv``, one
                axis per degree of freedom (:mod:`cforce.configuration`).
            collision_model: its collision geometry (Coal spheres, capsules,
                cylinders, boxes, triangle meshes); every object is part of the
                arm, fixed ones too.
            cam: a :class:`cforce.geometry.camera.PinholeCamera`.
            grid: the C-space grid; its box must lie within the joint limits.
            progress: show a tqdm progress bar on standard error.
            cache_dir: cache folder (default :func:`default_cache_dir`); ``False``
                disables the cache. A cached file whose stored key or arrays do
                not match is rebuilt (with a warning), never used.

        Raises:
            InvalidInputError: grid of the wrong dimension or outside the joint limits.
            ModelError: a joint or shape type the atlas cannot handle.
        """
        if not isinstance(cam, PinholeCamera):
            raise InvalidInputError(f"cam must be a PinholeCamera, got {type(cam).__name__}")
        if not isinstance(grid, CGrid):
            raise InvalidInputError(f"grid must be a CGrid, got {type(grid).__name__}")
        check_grid_within_limits(model, grid)
        arm = ArmDepth(model, collision_model, cam)
        key = atlas_key(model, collision_model, cam, grid)
        path = cache_path(cache_dir, key)
        if path is not None:
            if path.is_file():
                try:
                    atlas = cls.load(path, expected_key=key)
                except CacheError as exc:
                    warnings.warn(f"rebuilding the atlas: {exc}", stacklevel=2)
                else:
                    atlas.arm_depth = arm
                    return atlas
        layers, base, unit, seconds = build_layers(arm, grid, progress=progress)
        atlas = cls(grid, (cam.height, cam.width), layers, base, unit, key, build_time_s=seconds)
        atlas.arm_depth = arm
        if path is not None:
            try:
                atlas.save(path)
            except OSError as exc:  # a read-only or full cache must not stop the robot
                warnings.warn(f"could not cache the atlas at {path}: {exc}", stacklevel=2)
        return atlas

    # ---------------------------------------------------------------- save/load
    def save(self, path: str | os.PathLike) -> Path:
        """Write the atlas to ``path`` (``.npz``, no pickle), atomically. Returns the path."""
        return write_atlas(
            path, self.grid, self.image_shape, self.layers, self.base, self.unit, self.key
        )

    @classmethod
    def load(
        cls, path: str | os.PathLike, expected_key: str | None = None
    ) -> ManipulatorDepthAtlas:
        """Read an atlas written by :meth:`save`.

        Raises:
            CacheError: the file is missing, truncated or not an atlas, of another
                format version, has inconsistent arrays, or its stored key differs
                from ``expected_key``.
        """
        path = Path(path)
        data = read_arrays(path)
        try:
            return cls.from_stored(decode_arrays(data, expected_key, path))
        except CacheError:
            raise
        except (KeyError, ValueError, TypeError, IndexError, InvalidInputError) as exc:
            raise CacheError(
                f"{path}: corrupt atlas ({type(exc).__name__}: {exc})", path=path
            ) from exc

    @classmethod
    def from_stored(cls, stored: StoredAtlas) -> ManipulatorDepthAtlas:
        """The atlas of a file's content (:func:`cforce.atlas.cache.decode_arrays`)."""
        return cls(
            stored.grid, stored.image_shape, stored.layers, stored.base, stored.unit, stored.key
        )
