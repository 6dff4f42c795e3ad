"""The atlas on disk: the cache folder and the ``.npz`` file format (no pickle).

The paper notes that the ``M_dm`` data set "can be computed off-line whenever
the relative position between manipulator and camera is fixed"; the atlas is
therefore cached under its key (:func:`cforce.atlas.key.atlas_key`). A file
holds the format version, the key, the grid, the image shape, the depth
quantisation and, per layer ``i``, the arrays ``l{i}_axes``, ``l{i}_geometry``,
``l{i}_indptr``, ``l{i}_pixel``, ``l{i}_far`` and ``l{i}_near``
(:class:`cforce.atlas.layer.AtlasLayer`), and ``checksum``, the SHA-256 of all the
others (:func:`content_checksum`). Files are written atomically.

A cache must not lie: on load the checksum is recomputed and compared, so a file
rewritten under the right key with other depths, a truncated file or another
program's ``.npy`` under the atlas's name is reported (:class:`~cforce.errors.CacheError`,
naming the file and why) and, by :meth:`ManipulatorDepthAtlas.build`, rebuilt with a
warning; it is never used.
"""

from __future__ import annotations

import hashlib
import os
import tempfile
import zipfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from cforce.atlas.key import ATLAS_FORMAT
from cforce.atlas.layer import AtlasLayer
from cforce.errors import CacheError
from cforce.grid import CGrid

CACHE_ENV = "CFORCE_CACHE_DIR"
"""Environment variable naming the atlas cache folder."""


def default_cache_dir() -> Path:
    """The atlas cache folder: ``$CFORCE_CACHE_DIR`` or ``~/.cache/safe-coexistence``."""
    env = os.environ.get(CACHE_ENV)
    return Path(env) if env else Path.home() / ".cache" / "safe-coexistence"


def cache_path(cache_dir: str | os.PathLike | None | bool, key: str) -> Path | None:
    """The cache file of the atlas of ``key`` in ``cache_dir`` (default
    :func:`default_cache_dir`); ``None`` when ``cache_dir`` is ``False`` (no cache)."""
    if cache_dir is False:
        return None
    folder = Path(cache_dir) if cache_dir is not None else default_cache_dir()
    return folder / f"atlas-{key[:40]}.npz"


@dataclass(frozen=True)
class StoredAtlas:
    """The content of an atlas file, as the arguments of
    :class:`cforce.atlas.atlas.ManipulatorDepthAtlas`.

    Attributes:
        grid: the C-space grid.
        image_shape: ``(height, width)`` of the image, pixels.
        layers: the layers.
        base: depth of level 0, m.
        unit: depth of one level, m.
        key: the cache key the file was written under.
    """

    grid: CGrid
    image_shape: tuple[int, int]
    layers: tuple[AtlasLayer, ...]
    base: float
    unit: float
    key: str


def write_atlas(
    path: str | os.PathLike,
    grid: CGrid,
    image_shape: tuple[int, int],
    layers: Sequence[AtlasLayer],
    base: float,
    unit: float,
    key: str,
) -> Path:
    """Write an atlas's arrays to ``path`` (``.npz``), atomically. Returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    arrays: dict[str, NDArray] = {
        "format": np.array(ATLAS_FORMAT, dtype=np.int64),
        "key": np.array(key),
        "grid_lower": np.asarray(grid.lower, dtype=np.float64),
        "grid_upper": np.asarray(grid.upper, dtype=np.float64),
        "grid_shape": np.array(grid.shape, dtype=np.int64),
        "image_shape": np.array(image_shape, dtype=np.int64),
        "depth": np.array([base, unit], dtype=np.float64),
        "n_layers": np.array(len(layers), dtype=np.int64),
    }
    for i, layer in enumerate(layers):
        arrays[f"l{i}_axes"] = np.array(layer.axes, dtype=np.int64)
        arrays[f"l{i}_geometry"] = np.array(layer.geometry, dtype=np.str_)
        arrays[f"l{i}_indptr"] = layer.indptr
        arrays[f"l{i}_pixel"] = layer.pixel
        arrays[f"l{i}_far"] = layer.far
        arrays[f"l{i}_near"] = layer.near
    arrays["checksum"] = np.array(content_checksum(arrays))
    fd, tmp = tempfile.mkstemp(prefix=path.name, suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            np.savez(fh, **arrays)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def content_checksum(arrays: dict[str, NDArray]) -> str:
    """Hex SHA-256 of every array but ``checksum``: names, dtypes, shapes and bytes, by name."""
    digest = hashlib.sha256()
    for name in sorted(arrays):
        if name == "checksum":
            continue
        a = np.ascontiguousarray(arrays[name])
        digest.update(f"{name}\0{a.dtype.str}\0{a.shape}\0".encode())
        digest.update(a.tobytes())
    return digest.hexdigest()


def read_arrays(path: Path) -> dict[str, NDArray]:
    """The arrays of the ``.npz`` file at ``path``.

    Raises :class:`CacheError` when the file is missing, truncated, not a zip of
    arrays (a single ``.npy`` array, say), or holds pickled objects.
    """
    try:
        loaded = np.load(path, allow_pickle=False)
        if not isinstance(loaded, np.lib.npyio.NpzFile):
            raise CacheError(
                f"{path}: not an atlas file (a single {type(loaded).__name__}, not an .npz "
                "archive of arrays)",
                path=path,
            )
        with loaded as npz:
            return {name: npz[name] for name in npz.files}
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, KeyError) as exc:
        raise CacheError(
            f"{path}: not a readable atlas file ({type(exc).__name__}: {exc})", path=path
        ) from exc


def decode_arrays(data: dict[str, NDArray], expected_key: str | None, path: Path) -> StoredAtlas:
    """The :class:`StoredAtlas` held by the arrays ``data`` of the file ``path``.

    Raises :class:`CacheError` for another format version, a content checksum
    that is missing or does not match the arrays, or a key other than
    ``expected_key``; a missing or malformed array raises ``KeyError``,
    ``ValueError``, ``TypeError`` or ``IndexError`` (the caller reports the file
    as corrupt).
    """
    version = int(data["format"])
    if version != ATLAS_FORMAT:
        raise CacheError(
            f"{path}: atlas format {version}, this version reads {ATLAS_FORMAT}", path=path
        )
    stored = str(data["checksum"]) if "checksum" in data else None
    if stored != content_checksum(data):
        why = "no content checksum" if stored is None else "content checksum mismatch"
        raise CacheError(
            f"{path}: {why}: the arrays are not the ones written with this file", path=path
        )
    key = str(data["key"])
    if expected_key is not None and key != expected_key:
        raise CacheError(
            f"{path}: stale atlas (key {key[:12]}..., expected {expected_key[:12]}...)", path=path
        )
    grid = CGrid(data["grid_lower"], data["grid_upper"], data["grid_shape"].tolist())
    image_shape = tuple(int(v) for v in data["image_shape"])
    base, unit = (float(v) for v in data["depth"])
    layers = []
    n_pixels = image_shape[0] * image_shape[1]
    for i in range(int(data["n_layers"])):
        axes = tuple(int(a) for a in data[f"l{i}_axes"])
        layers.append(
            AtlasLayer(
                axes=axes,
                shape=tuple(grid.shape[a] for a in axes),
                geometry=tuple(str(g) for g in data[f"l{i}_geometry"]),
                indptr=data[f"l{i}_indptr"],
                pixel=data[f"l{i}_pixel"],
                far=data[f"l{i}_far"],
                near=data[f"l{i}_near"],
                n_pixels=n_pixels,
            )
        )
    return StoredAtlas(grid, image_shape, tuple(layers), base, unit, key)
