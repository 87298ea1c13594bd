"""The benchmark's metrics on inputs whose answer is known."""

import math

import numpy as np
import pytest

from bench.metrics import flip_error, reference_noise, relative_rmse


def test_identical_images_have_zero_error():
    image = np.random.default_rng(0).random((8, 9, 3))
    assert relative_rmse(image, image) == 0.0


def test_a_constant_offset_gives_offset_over_rms():
    reference = np.full((4, 4, 3), 2.0)
    assert relative_rmse(reference + 0.5, reference) == pytest.approx(0.25)


def test_a_scaled_image_gives_the_scale_error():
    reference = np.random.default_rng(1).random((16, 16, 3)) + 0.1
    assert relative_rmse(1.1 * reference, reference) == pytest.approx(0.1)


def test_mask_restricts_to_geometry_pixels():
    reference = np.ones((2, 2))
    test = np.array([[1.0, 1.0], [1.0, 9.0]])
    mask = np.array([[True, True], [True, False]])
    assert relative_rmse(test, reference, mask) == 0.0
    assert relative_rmse(test, reference) == pytest.approx(4.0)


def test_black_reference_has_no_relative_error():
    assert math.isnan(relative_rmse(np.ones((3, 3)), np.zeros((3, 3))))


def test_two_identical_halves_estimate_zero_noise_and_opposite_ones_their_spread():
    image = np.full((5, 5, 3), 1.0)
    assert reference_noise(image, image) == 0.0
    assert reference_noise(image * 1.2, image * 0.8) == pytest.approx(0.2)


def test_flip_is_zero_for_identical_and_grows_with_difference():
    pytest.importorskip("flip_evaluator")
    rng = np.random.default_rng(2)
    image = rng.random((32, 32, 3)).astype(np.float32) * 0.8
    assert flip_error(image, image) == pytest.approx(0.0, abs=1e-6)
    slightly, very = flip_error(image * 0.9, image), flip_error(image * 0.3, image)
    assert 0 < slightly < very <= 1


def test_interior_mask_drops_the_pixels_that_touch_the_background():
    from bench.metrics import interior_mask

    normal = np.zeros((5, 6, 3))
    normal[1:5, 1:5, 2] = 1.0          # a 4x4 block of geometry, touching the bottom edge
    interior = interior_mask(normal)
    expected = np.zeros((5, 6), bool)
    expected[2:4, 2:4] = True          # the image edge is not background: row 4 keeps its inner pixels
    expected[4, 2:4] = True
    np.testing.assert_array_equal(interior, expected)


def test_the_ray_casting_draws_cosine_weighted_rays():
    """What bench.screen_space_limit and the tests' ray casting (conftest) draw."""
    from ssdo_addon.scene.synthetic import cosine_directions

    normal = np.array([0.3, -0.5, 0.81])
    normal /= np.linalg.norm(normal)
    directions = cosine_directions(normal, 200000, np.random.default_rng(0))
    np.testing.assert_allclose(np.linalg.norm(directions, axis=1), 1.0, atol=1e-12)
    cosines = directions @ normal
    assert cosines.min() >= 0
    # density cos(theta) / pi: E[cos] = 2/3, E[cos^2] = 1/2
    assert cosines.mean() == pytest.approx(2 / 3, abs=3e-3)
    assert (cosines ** 2).mean() == pytest.approx(0.5, abs=3e-3)
