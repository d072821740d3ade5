"""Assets of the PushBox scene: AprilTag textures.

A tag texture is the tag36h11 marker (8 cells of black border and data) inside one cell of
white quiet zone, so the image is 10 cells wide and the tag's black square spans the central
80 % of it. Textures are generated with OpenCV's own tag dictionary and cached as PNGs in the
package, so the MJCF refers to a stable path.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

TAG_DIR = Path(__file__).resolve().parent / "assets" / "tags"
#: Width of the texture image over the width of the tag's black square.
TAG_MARGIN_RATIO = 10.0 / 8.0
_PIXELS_PER_CELL = 32


def tag_image(tag_id: int, pixels_per_cell: int = _PIXELS_PER_CELL) -> np.ndarray:
    """The tag36h11 marker ``tag_id`` with its white quiet zone, (10·ppc, 10·ppc) uint8."""
    dictionary = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_APRILTAG_36h11)
    marker = cv2.aruco.generateImageMarker(dictionary, int(tag_id), 8 * pixels_per_cell, borderBits=1)
    return cv2.copyMakeBorder(marker, *(4 * [pixels_per_cell]), cv2.BORDER_CONSTANT, value=255)


def tag_texture_path(tag_id: int) -> Path:
    """Path of the PNG texture of tag ``tag_id``, written on first use."""
    path = TAG_DIR / f"tag36h11_{int(tag_id):03d}.png"
    if not path.exists():
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(".tmp.png")
        cv2.imwrite(str(tmp), tag_image(tag_id))
        tmp.replace(path)
    return path
