"""The laws on Python floats (:class:`JointStiffness`) against the laws' NumPy path, bit for bit.

The same operations in the same order on the same numbers, so the test asks
for equality (``np.array_equal``), not closeness.
"""

import math

import numpy as np
import pytest

from safe_brachistochrone.closed_loop.config import LawConfig
from safe_brachistochrone.closed_loop.factories import make_law
from safe_brachistochrone.control.law_step import JointStiffness
from safe_brachistochrone.control.laws import Law
from safe_brachistochrone.errors import InvalidInputError
from safe_brachistochrone.hardware.arm import load_arm


@pytest.fixture(scope="module")
def arm():
    return load_arm()


def _inputs(rng, law):
    """Joint speeds (rad/s) and C-forces (N m): random, zero, and on the saturation edges."""
    yield np.zeros(3), np.zeros(3)
    for scale in (1e-6, 0.05, 1.0, 30.0, 1e200):
        for _ in range(40):
            yield rng.normal(size=3) * scale, np.abs(rng.normal(size=3)) * scale * rng.integers(2)
    hi = np.broadcast_to(law.sigma_hi, (3,))
    spp = law.range.stiffness_per_pressure
    for gain in ("K1", "K2"):  # where numerator == hi * denominator: the saturation's edge
        if hasattr(law, gain):
            edge = spp * getattr(law, gain) / hi
            yield edge, edge
            yield np.nextafter(edge, 0), np.nextafter(edge, np.inf)
    if hasattr(law, "gamma"):  # the blended law's allowance at zero and below
        edge = law.K1 / law.gamma
        yield np.full(3, 0.3), edge
        yield np.full(3, 0.3), -np.nextafter(edge, np.inf)


#: The laws of Section IV, all on the float path.
FLOAT_LAWS = (Law.MAX, Law.MIN, Law.V_VST, Law.CF_VST_A, Law.CF_VST_B, Law.BLENDED)


@pytest.mark.parametrize("name", FLOAT_LAWS)
def test_joint_stiffness_is_the_laws_stiffness_bit_for_bit(arm, name):
    law = make_law(name, arm, LawConfig())
    fast = JointStiffness(law)
    assert fast._kind is not None  # the float path, not the law's own
    rng = np.random.default_rng(7)
    for k, (qdot, F_R) in enumerate(_inputs(rng, law)):
        want = law.stiffness(qdot, F_R)
        got = fast(qdot, F_R)
        assert got.shape == want.shape and np.array_equal(got, want), (k, qdot, F_R)


def test_joint_stiffness_refuses_what_the_law_refuses(arm):
    fast = JointStiffness(make_law(Law.BLENDED, arm, LawConfig()))
    for bad in (math.nan, math.inf):
        with pytest.raises(InvalidInputError, match="qdot must be finite"):
            fast(np.array([0.1, bad, 0.0]), np.zeros(3))
    with pytest.raises(InvalidInputError, match="F_R"):
        fast(np.zeros(3), np.zeros(4))
    # Another shape is the law's business: a batch of joint vectors.
    batch = np.full((2, 3), 0.2)
    assert np.array_equal(fast(batch, batch), fast.law.stiffness(batch, batch))
