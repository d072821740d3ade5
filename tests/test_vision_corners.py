"""Sub-pixel corners from the tag's edges, the code check, undistortion: on images with known truth."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from robosuite_push.vision.corners import CodeBook, Undistorter, read_code, refine_quad

SS = 8  # supersampling of the synthetic images


def tag_texture(tag_id: int, cell: int = 40) -> tuple[np.ndarray, np.ndarray]:
    """The printed tag (black square plus a one-cell white quiet zone) and its black square's
    corners in that image (OpenCV order, pixel-corner coordinates)."""
    d = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_APRILTAG_36h11)
    marker = cv2.aruco.generateImageMarker(d, tag_id, 8 * cell, borderBits=1)
    img = cv2.copyMakeBorder(marker, cell, cell, cell, cell, cv2.BORDER_CONSTANT, value=255)
    a, b = cell, 9 * cell
    return img, np.array([[a, a], [b, a], [b, b], [a, b]], dtype=np.float64)


def render(tag_id: int, corners_px: np.ndarray, size=(320, 240), background=90, blur=0.0, noise=0.0, seed=0):
    """An image of the tag whose black square has ``corners_px`` (OpenCV pixel convention), box-filtered
    from an 8x supersampled rendering (so the truth is exact), optionally blurred and noisy."""
    tex, src = tag_texture(tag_id)
    w, h = size
    # corners in the supersampled image's pixel-corner coordinates
    dst = (np.asarray(corners_px) + 0.5) * SS
    # texture pixel-corner coords -> supersampled pixel-corner coords; warpPerspective maps centres
    hmat = cv2.getPerspectiveTransform(src.astype(np.float32), dst.astype(np.float32))
    shift = np.array([[1, 0, 0.5], [0, 1, 0.5], [0, 0, 1]])
    hmat_c = np.linalg.inv(shift) @ hmat @ shift  # centre-to-centre
    big = cv2.warpPerspective(tex, hmat_c, (w * SS, h * SS), flags=cv2.INTER_LINEAR,
                              borderMode=cv2.BORDER_CONSTANT, borderValue=-1)
    mask = cv2.warpPerspective(np.ones_like(tex), hmat_c, (w * SS, h * SS), flags=cv2.INTER_NEAREST)
    big = np.where(mask > 0, big, background).astype(np.float32)
    img = cv2.resize(big, (w, h), interpolation=cv2.INTER_AREA)
    if blur:
        img = cv2.GaussianBlur(img, (0, 0), blur)
    if noise:
        img = img + np.random.default_rng(seed).normal(0, noise, img.shape)
    return np.clip(np.rint(img), 0, 255).astype(np.uint8)


QUADS = {
    "frontal": np.array([[100.3, 60.7], [180.1, 62.2], [178.6, 141.9], [99.2, 140.4]]),
    "oblique": np.array([[90.4, 80.2], [200.7, 70.9], [185.3, 120.6], [95.8, 135.1]]),
    "rotated": np.array([[160.2, 40.5], [215.9, 100.1], [156.4, 155.8], [100.7, 96.2]]),
    "small": np.array([[150.2, 110.6], [172.3, 111.1], [171.7, 133.4], [149.5, 132.9]]),
}


@pytest.mark.parametrize("name", list(QUADS))
def test_corners_unbiased_and_precise(name):
    truth = QUADS[name]
    img = render(5, truth)
    rng = np.random.default_rng(1)
    start = truth + rng.uniform(-1.0, 1.0, truth.shape)  # a rough detection
    fit = refine_quad(img, start)
    assert fit is not None
    err = np.linalg.norm(fit.corners - truth, axis=1)
    # An edge along the pixel grid keeps one sub-pixel phase all along (up to 0.08 px of the
    # linear interpolation's error); cells under 3 px (the small tag) leave the profiles little room.
    tol = 0.4 if name == "small" else 0.1 if name == "frontal" else 0.03
    assert err.max() < tol, f"{name}: corner errors {err.round(3)} px"
    assert fit.edge_rms_px < 0.1 and fit.inlier_fraction > 0.9 and fit.contrast > 100


def test_corners_with_blur_and_noise():
    truth = QUADS["oblique"]
    img = render(5, truth, blur=1.2, noise=4.0)
    fit = refine_quad(img, truth + 0.8)
    assert fit is not None
    assert np.linalg.norm(fit.corners - truth, axis=1).max() < 0.15
    clean = refine_quad(render(5, truth, blur=1.2), truth + 0.8)
    assert fit.edge_rms_px > 2 * clean.edge_rms_px  # the noise shows in the fit's quality figure


def test_refine_fails_cleanly():
    truth = QUADS["frontal"]
    img = render(5, truth)
    assert refine_quad(img, truth + 40.0) is None  # nothing there
    assert refine_quad(img, truth - [99.0, 0.0]) is None  # runs off the image
    assert refine_quad(img, np.full((4, 2), np.nan)) is None
    assert refine_quad(np.full((240, 320), 128, np.uint8), truth) is None  # no contrast


def test_code_check_tells_id_and_orientation():
    truth = QUADS["rotated"]
    img = render(7, truth)
    codes = CodeBook()
    bits, frame_errors = read_code(img, truth)
    assert frame_errors == 0
    assert codes.distance(bits, 7) == 0
    assert min(codes.distance(bits, t) for t in range(587) if t != 7) >= 9  # tag36h11: distance 11
    turned, _ = read_code(img, np.roll(truth, 1, axis=0))  # the corners a quarter turn off
    assert codes.distance(turned, 7) > 5


def test_undistorter_round_trip_and_frame():
    k = np.array([[300.0, 0, 160.0], [0, 300.0, 120.0], [0, 0, 1]])
    und = Undistorter(k, np.array([-0.25, 0.08, 0.001, -0.001, 0.0]), (320, 240))
    pts = np.array([[10.0, 12.0], [160.0, 120.0], [300.0, 220.0]])
    np.testing.assert_allclose(und.undistort(und.distort(pts)), pts, atol=1e-6)
    assert np.linalg.norm(und.distort(pts)[0] - pts[0]) > 5  # barrel distortion moves the corner
    # a tag rendered, then distorted: undistorting the frame makes its corners fit straight lines again
    truth = QUADS["frontal"] + [-60.0, -30.0]
    ideal = render(3, truth)
    map_x, map_y = np.meshgrid(np.arange(320, dtype=np.float32), np.arange(240, dtype=np.float32))
    raw_pts = np.stack([map_x, map_y], axis=-1).reshape(-1, 2)
    und_pts = und.undistort(raw_pts).reshape(240, 320, 2).astype(np.float32)
    distorted = cv2.remap(ideal, und_pts[..., 0], und_pts[..., 1], cv2.INTER_LINEAR, borderValue=90)
    fit = refine_quad(und.frame(distorted), truth + 0.5)
    assert fit is not None
    assert np.linalg.norm(fit.corners - truth, axis=1).max() < 0.15
    assert Undistorter(k, np.zeros(5), (320, 240)).frame(ideal) is ideal
