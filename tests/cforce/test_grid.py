import numpy as np
import pytest

from cforce import CGrid, InvalidInputError


def test_centres_and_indices():
    g = CGrid([-1.0, 0.0], [1.0, 1.0], (4, 2))
    assert g.n_cells == 8 and g.ndim == 2
    assert g.cell_size == pytest.approx([0.5, 0.5])
    assert g.axes[0] == pytest.approx([-0.75, -0.25, 0.25, 0.75])
    assert g.centers.shape == (8, 2)
    # C order: the last axis runs fastest.
    assert g.centers[1] == pytest.approx([-0.75, 0.75])
    for flat, c in enumerate(g.centers):
        idx = g.index_of(c)
        assert np.ravel_multi_index(idx, g.shape) == flat
        assert g.center(idx) == pytest.approx(c)
    assert g.index_of([5.0, -3.0]) == (3, 0)  # clipped
    assert g.contains([1.0, 1.0]) and not g.contains([1.01, 0.5])


def test_indices_of_is_index_of_for_many():
    g = CGrid([-1.0, 0.0], [1.0, 1.0], (4, 2))
    Q = np.vstack([g.centers, [[5.0, -3.0], [-1.0, 1.0]]])
    np.testing.assert_array_equal(g.indices_of(Q), [g.index_of(q) for q in Q])
    with pytest.raises(InvalidInputError, match="shape"):
        g.indices_of([[0.0, 0.5, 1.0]])
    with pytest.raises(InvalidInputError, match="finite"):
        g.indices_of([[np.nan, 0.5]])


def test_neighborhood_offsets_cover_the_ball():
    g = CGrid([0, 0, 0], [1, 1, 1], (10, 10, 10))
    offs = g.neighborhood_offsets(0.25)
    rng = np.random.default_rng(0)
    for _ in range(50):
        q = rng.uniform(0.3, 0.7, 3)
        base = np.array(g.index_of(q))
        near = {tuple(base + o) for o in offs}
        for c in g.centers[np.linalg.norm(g.centers - q, axis=1) <= 0.25]:
            assert g.index_of(c) in near


@pytest.mark.parametrize(
    ("lower", "upper", "shape", "message"),
    [
        ([0, 0], [1], (2, 2), "same, non-zero length"),
        ([0, 1], [1, 1], (2, 2), "axis 1"),
        ([0, 0], [1, np.inf], (2, 2), "finite"),
        ([0, 0], [1, 1], (2, 0), "positive integers"),
        ([0, 0], [1, 1], (2, 2.5), "positive integers"),
    ],
)
def test_bad_grids_refused(lower, upper, shape, message):
    with pytest.raises(InvalidInputError, match=message):
        CGrid(lower, upper, shape)


def test_bad_configuration_refused():
    g = CGrid([0, 0], [1, 1], (2, 2))
    with pytest.raises(InvalidInputError, match="3 values"):
        g.index_of([0, 0, 0])
    with pytest.raises(InvalidInputError, match="finite"):
        g.index_of([np.nan, 0])
