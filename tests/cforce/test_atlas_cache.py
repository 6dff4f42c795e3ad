"""Caches that cannot lie: a content checksum is written with every atlas file and verified
on load; a tampered, foreign or truncated file is reported (the file and why) and rebuilt.

Each case writes the bad file where :meth:`ManipulatorDepthAtlas.build` looks for the
atlas, then checks that ``build`` warns naming the file, rebuilds the atlas exactly
(the same arrays as a fresh build), replaces the file, and that an explicit
:meth:`ManipulatorDepthAtlas.load` raises :class:`CacheError`, never a TypeError.
"""

from __future__ import annotations

import re

import numpy as np
import pytest

from cforce.atlas.atlas import ManipulatorDepthAtlas
from cforce.atlas.cache import cache_path, content_checksum, read_arrays
from cforce.errors import CacheError


def _arrays(path):
    with np.load(path) as npz:
        return {k: npz[k] for k in npz.files}


def _zeroed_depths(path):
    """The right key and checksum field of the old file, every far depth set to 0."""
    arrays = _arrays(path)
    for name in arrays:
        if name.endswith("_far"):
            arrays[name] = np.zeros_like(arrays[name])
    np.savez(path, **arrays)


def _foreign_npy(path):
    """Another program's single array under the atlas's name."""
    with path.open("wb") as fh:
        np.save(fh, np.arange(10.0))


def _truncated(path):
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 3])


def _no_checksum(path):
    """A file as an older version wrote it: every array, no checksum."""
    arrays = _arrays(path)
    del arrays["checksum"]
    np.savez(path, **arrays)


def _swapped_layers(path):
    """Arrays moved between layers: each array intact, the whole not what was written."""
    arrays = _arrays(path)
    arrays["l1_far"], arrays["l2_far"] = arrays["l2_far"], arrays["l1_far"]
    np.savez(path, **arrays)


CASES = {
    "zeroed depths": (_zeroed_depths, "content checksum mismatch"),
    "foreign npy": (_foreign_npy, "not an atlas file"),
    "truncated": (_truncated, "not a readable atlas file"),
    "no checksum": (_no_checksum, "no content checksum"),
    "swapped layers": (_swapped_layers, "checksum mismatch|corrupt atlas"),
}


@pytest.mark.parametrize("case", list(CASES))
def test_a_lying_cache_is_reported_and_rebuilt(
    softarm, small_camera, small_grid, small_atlas, tmp_path, case
):
    spoil, why = CASES[case]
    model, geometry = softarm
    path = cache_path(tmp_path, small_atlas.key)
    small_atlas.save(path)
    spoil(path)
    with pytest.raises(CacheError, match=why) as info:
        ManipulatorDepthAtlas.load(path, expected_key=small_atlas.key)
    assert info.value.path == path
    with pytest.warns(UserWarning, match=re.escape(str(path)) + ".*(" + why + ")"):
        rebuilt = ManipulatorDepthAtlas.build(
            model, geometry, small_camera, small_grid, cache_dir=tmp_path
        )
    assert np.isfinite(rebuilt.build_time_s)  # built, not read
    for fresh, again in zip(small_atlas.layers, rebuilt.layers, strict=True):
        np.testing.assert_array_equal(fresh.far, again.far)
        np.testing.assert_array_equal(fresh.pixel, again.pixel)
    # the file was replaced by a good one, which is now read, not rebuilt
    assert np.isnan(
        ManipulatorDepthAtlas.build(
            model, geometry, small_camera, small_grid, cache_dir=tmp_path
        ).build_time_s
    )


def test_checksum_covers_every_array_and_its_type(small_atlas, tmp_path):
    path = small_atlas.save(tmp_path / "a.npz")
    arrays = read_arrays(path)
    assert str(arrays["checksum"]) == content_checksum(arrays)
    for name in ("key", "depth", "l0_pixel", "grid_shape"):
        changed = dict(arrays)
        changed[name] = arrays[name].copy() if arrays[name].ndim else arrays[name]
        if name == "key":
            changed[name] = np.array("f" * 64)
        elif name == "grid_shape":
            changed[name] = arrays[name].astype(np.int32)  # same values, another dtype
        else:
            changed[name] = (
                np.where(
                    np.arange(changed[name].size) == 0,
                    changed[name].reshape(-1) + 1,
                    changed[name].reshape(-1),
                )
                .reshape(arrays[name].shape)
                .astype(arrays[name].dtype)
            )
        assert content_checksum(changed) != content_checksum(arrays), name
