import numpy as np
import pytest

from cforce import DepthSensor, InvalidInputError


def _image(z=1.0, shape=(200, 200)):
    return np.full(shape, float(z))


def test_default_sensor_is_transparent():
    img = _image()
    img[0, 0] = np.inf
    img[1, 1] = np.nan
    out = DepthSensor().measure(img)
    assert np.array_equal(out, img, equal_nan=True)
    assert out is not img


def test_noise_grows_with_distance():
    s = DepthSensor(noise_a=0.002, noise_b=0.005, seed=1)
    for z in (0.5, 2.0):
        out = s.measure(_image(z))
        sigma = 0.002 + 0.005 * z * z
        # 40000 samples: the sample std's relative standard error is 1/sqrt(2N) = 0.35 %.
        assert np.std(out - z) == pytest.approx(sigma, rel=0.02)
        assert np.mean(out - z) == pytest.approx(0.0, abs=4 * sigma / 200)


def test_inf_stays_and_nonpositive_becomes_nan():
    img = _image(0.01)
    img[:10] = np.inf
    out = DepthSensor(noise_a=0.05, seed=2).measure(img)
    assert np.all(np.isinf(out[:10]))
    rest = out[10:]
    assert np.isnan(rest).mean() > 0.3  # about P(N(0.01, 0.05) <= 0) = 42 %
    assert np.all(rest[~np.isnan(rest)] > 0)


def test_dropouts_and_quantisation():
    s = DepthSensor(dropout_rate=0.1, quantisation=0.005, noise_a=0.01, seed=3)
    out = s.measure(_image(1.2345))
    rate = np.isnan(out).mean()
    # Binomial with n = 40000, p = 0.1: standard deviation 0.0015; allow 5 of them.
    assert rate == pytest.approx(0.1, abs=0.0075)
    kept = out[~np.isnan(out)]
    assert np.allclose(kept / 0.005, np.round(kept / 0.005), atol=1e-9)


def test_seeded_and_reproducible():
    a = DepthSensor(noise_a=0.01, dropout_rate=0.05, seed=7).measure(_image())
    b = DepthSensor(noise_a=0.01, dropout_rate=0.05, seed=7).measure(_image())
    c = DepthSensor(noise_a=0.01, dropout_rate=0.05, seed=8).measure(_image())
    assert np.array_equal(a, b, equal_nan=True)
    assert not np.array_equal(a, c, equal_nan=True)
    s = DepthSensor(noise_a=0.01, seed=7)
    first = s.measure(_image())
    s.reset()
    assert np.array_equal(first, s.measure(_image()))


def test_latency_delivers_old_frames():
    s = DepthSensor(latency=0.05)
    dt = 0.02
    for k in range(10):
        t = k * dt
        out = s.observe(t, _image(1.0 + k, (2, 2)))
        if t < 0.05 - 1e-12:
            assert out is None
        else:
            # Latest capture at or before t - 0.05.
            k_due = int(np.floor((t - 0.05) / dt + 1e-9))
            assert out[0, 0] == pytest.approx(1.0 + k_due)
    with pytest.raises(InvalidInputError, match="precedes"):
        s.observe(0.0, _image(1.0, (2, 2)))
    assert DepthSensor().observe(0.0, _image(3.0, (2, 2)))[0, 0] == 3.0


@pytest.mark.parametrize(
    "kw, match",
    [
        (dict(noise_a=-0.1), "noise_a"),
        (dict(noise_b=float("inf")), "noise_b"),
        (dict(dropout_rate=1.5), "dropout_rate"),
        (dict(latency=-1.0), "latency"),
        (dict(quantisation="1mm"), "quantisation"),
    ],
)
def test_bad_parameters(kw, match):
    with pytest.raises(InvalidInputError, match=match):
        DepthSensor(**kw)


def test_bad_images():
    s = DepthSensor()
    with pytest.raises(InvalidInputError, match="negative"):
        s.measure(-_image())
    with pytest.raises(InvalidInputError, match="2-D"):
        s.measure(np.ones(5))


def test_typical_tof_figures():
    s = DepthSensor.typical_tof()
    assert s.noise_sigma(1.0) == pytest.approx(0.01)
