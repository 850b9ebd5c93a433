"""render_silhouette and crop_image: known answers by construction, layouts, argument checks."""
import numpy as np
import pytest

import posewatch


def square_mesh(half_m):
    """A square of half-side half_m metres at Z = 0 (two triangles), facing the camera."""
    v = np.array([[-half_m, -half_m, 0], [half_m, -half_m, 0], [half_m, half_m, 0], [-half_m, half_m, 0]], np.float32)
    f = np.array([[0, 1, 2], [0, 2, 3]], np.int32)
    return v, f


def test_silhouette_of_a_square_covers_exactly_the_pixel_centres_inside_it():
    # u = 112 (1 + s (X + tx)): with s = 0.9, tx = 0.05, half = 0.3 the square spans u in [86.8, 147.28] and
    # v in [79.24, 139.72] (ty = -0.025); at Z = 0 GraphCMR's f = 5000 perspective camera projects exactly so.
    # No edge is near a pixel centre (x.5), so the 1/256 px rounding of the rasterizer cannot move one.
    s, tx, ty, half = 0.9, 0.05, -0.025, 0.3
    v, f = square_mesh(half)
    sil = posewatch.render_silhouette(v, [s, tx, ty], size=224, faces=f)
    assert sil.shape == (224, 224) and sil.dtype == np.uint8
    centres = np.arange(224) + 0.5
    inside_u = (centres >= 112 * (1 + s * (-half + tx))) & (centres <= 112 * (1 + s * (half + tx)))
    inside_v = (centres >= 112 * (1 + s * (-half + ty))) & (centres <= 112 * (1 + s * (half + ty)))
    expected = np.outer(inside_v, inside_u).astype(np.uint8) * 255
    assert np.array_equal(sil, expected)


def test_silhouette_is_empty_below_graphcmrs_far_plane_and_uses_the_builtin_faces_by_default():
    m = posewatch.BodyModel.builtin()
    verts = m.forward(np.zeros((1, 72), np.float32))["vertices"][0]
    full = posewatch.render_silhouette(verts, [0.9, 0.0, 0.2])
    assert full.max() == 255 and 500 < (full > 0).sum() < 224 * 224 / 2
    assert np.array_equal(full, posewatch.render_silhouette(verts, [0.9, 0.0, 0.2], faces=m))
    assert np.array_equal(full, posewatch.render_silhouette(np.asfortranarray(verts), np.array([0.9, 0.0, 0.2])))
    assert (posewatch.render_silhouette(verts, [0.4, 0.0, 0.2]) == 0).all()  # s < 0.446: beyond 100 m
    small = posewatch.render_silhouette(verts, [0.9, 0.0, 0.2], size=112)
    assert small.shape == (112, 112)


def test_silhouette_argument_errors_name_the_argument():
    v, f = square_mesh(0.3)
    with pytest.raises(posewatch.InvalidArgumentError, match=r"camera: expected a float array of shape \[3\], "
                                                            r"found float64 array of shape \(2,\)"):
        posewatch.render_silhouette(v, [0.9, 0.0], faces=f)
    with pytest.raises(posewatch.InvalidArgumentError, match="faces: the body model 'posewatch-body' has"):
        posewatch.render_silhouette(v, [0.9, 0.0, 0.0])
    with pytest.raises(posewatch.InvalidArgumentError, match="faces: expected an integer array"):
        posewatch.render_silhouette(v, [0.9, 0.0, 0.0], faces=f.astype(np.float32))
    with pytest.raises(posewatch.InvalidArgumentError, match="INVALID_ARGUMENT"):  # C++ check: index out of range
        posewatch.render_silhouette(v, [0.9, 0.0, 0.0], faces=f + 10)


def gradient_image(h=240, w=320):
    y, x = np.mgrid[0:h, 0:w]
    return np.stack([x % 256, y % 256, (x + y) % 256], axis=-1).astype(np.uint8)


def test_crop_of_a_window_the_size_of_the_crop_is_the_image_window_with_zero_padding():
    img = gradient_image()
    # Side 200 * 1.0 = 200 px = the crop size, centred at (50, 50) (binary-exact, so GraphCMR's float64 window
    # arithmetic gives exactly columns [-50, 150), rows [-50, 150)): no resampling, zero outside the image.
    crop = posewatch.crop_image(img, [50.0, 50.0], 1.0, size=200)
    assert crop.shape == (200, 200, 3) and crop.dtype == np.uint8
    expected = np.zeros((200, 200, 3), np.uint8)
    expected[50:, 50:] = img[0:150, 0:150]
    assert np.array_equal(crop, expected)


def test_crop_accepts_fortran_strided_grey_and_float_images_with_identical_results():
    img = gradient_image()
    ref = posewatch.crop_image(img, [160.5, 120.0], 1.3, size=128)
    assert np.array_equal(posewatch.crop_image(np.asfortranarray(img), [160.5, 120.0], 1.3, size=128), ref)
    big = np.zeros((480, 640, 3), np.uint8)
    big[::2, ::2] = img
    assert np.array_equal(posewatch.crop_image(big[::2, ::2], [160.5, 120.0], 1.3, size=128), ref)
    bgr_view = img[:, :, ::-1]  # negative channel stride: copied, channel order as given
    assert np.array_equal(posewatch.crop_image(bgr_view, [160.5, 120.0], 1.3, size=128), ref[:, :, ::-1])
    exact = posewatch.crop_image(img, [100.0, 100.0], 1.0, size=200)  # window [0, 200) x [0, 200)
    assert np.array_equal(exact, img[:200, :200])
    grey = posewatch.crop_image(img[:, :, 0].copy(), [100.0, 100.0], 1.0, size=200)
    assert grey.shape == (200, 200) and np.array_equal(grey, exact[:, :, 0])
    f = posewatch.crop_image(img.astype(np.float32), [100.0, 100.0], 1.0, size=200)
    assert f.dtype == np.float32 and np.array_equal(f, exact.astype(np.float32))


def test_crop_argument_errors_name_the_argument():
    img = gradient_image()
    with pytest.raises(posewatch.InvalidArgumentError, match=r"image: expected a uint8 or float32 image of shape "
                                                            r"\[H,W\] or \[H,W,C\].*found float64 array"):
        posewatch.crop_image(img.astype(np.float64), [100.0, 90.0], 1.0)
    with pytest.raises(posewatch.InvalidArgumentError, match=r"found uint8 array of shape \(240, 320, 5\)"):
        posewatch.crop_image(np.zeros((240, 320, 5), np.uint8), [100.0, 90.0], 1.0)
    with pytest.raises(posewatch.InvalidArgumentError, match="scale > 0"):
        posewatch.crop_image(img, [100.0, 90.0], -1.0)
    with pytest.raises(posewatch.InvalidArgumentError, match=r"center: expected a float array of shape \[2\]"):
        posewatch.crop_image(img, [100.0, 90.0, 1.0], 1.0)
