"""The manipulator depth atlas: ``M_dm(q)`` for every cell of a C-space grid (paper, Section II-A).

The paper computes the arm's depth map off-line "whenever the relative
position between manipulator and camera is fixed"; the atlas holds it, per
layer of shapes moved by the same joints (:mod:`~cforce.atlas.layer`), cast by
:mod:`~cforce.atlas.build`, cached on disk under the key of
:mod:`~cforce.atlas.key` in the format of :mod:`~cforce.atlas.cache`, with
per-cell summaries for images near the camera (:mod:`~cforce.atlas.cellpath`).
"""

from cforce.atlas.atlas import ManipulatorDepthAtlas
from cforce.atlas.cache import CACHE_ENV, StoredAtlas, default_cache_dir
from cforce.atlas.key import ATLAS_FORMAT, DEPTH_UNIT, atlas_key
from cforce.atlas.layer import MAX_LEVEL, AtlasLayer, PixelMajor

__all__ = [
    "ATLAS_FORMAT",
    "AtlasLayer",
    "CACHE_ENV",
    "DEPTH_UNIT",
    "MAX_LEVEL",
    "ManipulatorDepthAtlas",
    "PixelMajor",
    "StoredAtlas",
    "atlas_key",
    "default_cache_dir",
]
