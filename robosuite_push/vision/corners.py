"""Sub-pixel tag corners from the tag's four edges, and a check of the tag's code.

A tag's black square is bounded by four straight edges. Each edge is located at sub-pixel
precision along many short intensity profiles across it: the position where the profile crosses
halfway between the black level inside and the white level outside (for an edge blurred by a
symmetric point-spread function, exactly the edge). A robust straight-line fit through those
positions gives the edge; adjacent edges meet at the corners. On PushBox renders (known truth)
the corners come out unbiased to 0.01 px with a spread of about 0.02 px, where OpenCV's
``CORNER_REFINE_APRILTAG`` (and the AprilTag C library, whose corners it matches within 0.03 px)
puts them about +0.45 px off in x and y: their pixel grid is offset by half a pixel from
OpenCV's, whose pixel centres are at integer coordinates (the convention of the camera matrix).

Coordinates: OpenCV's pixel convention (the centre of the top-left pixel is (0, 0)). A frame
with lens distortion is undistorted first (:class:`Undistorter`), so edges are straight lines
and corners are *undistorted* pixel coordinates of the same camera matrix.

Corner order: OpenCV's (top-left, top-right, bottom-right, bottom-left of the printed tag).

The inner loops are compiled with numba (``cache=True``: compiled once per machine).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numba
import numpy as np

#: Cells across a tag36h11 black square: 6 data cells and a 1-cell black border each side.
TAG_CELLS = 8


class Undistorter:
    """Removes lens distortion from frames and maps points between raw and undistorted pixels.

    Args:
        matrix: (3, 3) camera matrix ``K``.
        distortion: OpenCV distortion coefficients (4–14 values); all zeros: nothing to do.
        size: ``(width, height)`` of the frames.

    The undistorted image uses the same camera matrix (``K``), so undistorted pixel coordinates
    are those of the ideal pinhole camera with ``K``; poses are solved with zero distortion.
    """

    def __init__(self, matrix: np.ndarray, distortion: np.ndarray | None, size: tuple[int, int]) -> None:
        self.matrix = np.asarray(matrix, dtype=np.float64)
        dist = np.zeros(5) if distortion is None else np.asarray(distortion, dtype=np.float64).ravel()
        self.distortion = dist
        self.identity = not np.any(dist)
        self.size = (int(size[0]), int(size[1]))
        self._maps = None
        if not self.identity:
            self._maps = cv2.initUndistortRectifyMap(
                self.matrix, self.distortion, None, self.matrix, self.size, cv2.CV_16SC2
            )

    def frame(self, gray: np.ndarray) -> np.ndarray:
        """The undistorted frame (the frame itself when there is no distortion)."""
        if self.identity:
            return gray
        return cv2.remap(gray, self._maps[0], self._maps[1], cv2.INTER_LINEAR)

    def distort(self, points: np.ndarray) -> np.ndarray:
        """Undistorted pixel coordinates (..., 2) → raw pixel coordinates (..., 2)."""
        pts = np.asarray(points, dtype=np.float64)
        if self.identity:
            return pts
        flat = pts.reshape(-1, 2)
        homog = np.column_stack([flat, np.ones(len(flat))]) @ np.linalg.inv(self.matrix).T
        raw, _ = cv2.projectPoints(homog, np.zeros(3), np.zeros(3), self.matrix, self.distortion)
        return raw.reshape(pts.shape)

    def undistort(self, points: np.ndarray) -> np.ndarray:
        """Raw pixel coordinates (..., 2) → undistorted pixel coordinates (..., 2)."""
        pts = np.asarray(points, dtype=np.float64)
        if self.identity:
            return pts
        out = cv2.undistortPointsIter(
            pts.reshape(-1, 1, 2), self.matrix, self.distortion, None, self.matrix,
            (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 40, 1e-10),
        )
        return out.reshape(pts.shape)


@dataclass(frozen=True)
class EdgeFit:
    """The result of :func:`refine_quad`.

    Attributes:
        corners: (4, 2) refined corners, pixels, OpenCV's order.
        edge_rms_px: RMS distance of the edge samples from their fitted lines, pixels: how cleanly
            the edges are seen (blur, noise, partial occlusion raise it).
        contrast: median white-minus-black step across the edges, grey levels (0–255).
        inlier_fraction: fraction of the edge profiles kept by the robust line fits.
        side_px: mean edge length, pixels.
    """

    corners: np.ndarray
    edge_rms_px: float
    contrast: float
    inlier_fraction: float
    side_px: float


@numba.njit(cache=True, nogil=True)
def _bilinear(img, x, y):
    x0 = int(np.floor(x))
    y0 = int(np.floor(y))
    fx = x - x0
    fy = y - y0
    a = img[y0, x0] * (1.0 - fx) + img[y0, x0 + 1] * fx
    b = img[y0 + 1, x0] * (1.0 - fx) + img[y0 + 1, x0 + 1] * fx
    return a * (1.0 - fy) + b * fy


@numba.njit(cache=True, nogil=True)
def _fit_line(px, py, w, k):
    """Weighted total-least-squares line: (cx, cy, nx, ny)."""
    sw = 0.0
    cx = 0.0
    cy = 0.0
    for j in range(k):
        if w[j] > 0.0:
            sw += w[j]
            cx += w[j] * px[j]
            cy += w[j] * py[j]
    cx /= sw
    cy /= sw
    sxx = 0.0
    syy = 0.0
    sxy = 0.0
    for j in range(k):
        if w[j] <= 0.0:
            continue
        dx = px[j] - cx
        dy = py[j] - cy
        sxx += w[j] * dx * dx
        syy += w[j] * dy * dy
        sxy += w[j] * dx * dy
    theta = 0.5 * np.arctan2(2.0 * sxy, sxx - syy)
    return cx, cy, -np.sin(theta), np.cos(theta)


@numba.njit(cache=True, nogil=True)
def _refine(img, quad, radius, passes, min_contrast, out):
    """Numba kernel of :func:`refine_quad`. ``out`` (4, 2) receives the corners; returns
    ``(status, edge_rms, contrast, inlier_fraction)``, status 0 on success."""
    h, w = img.shape
    q = quad.copy()
    side = 0.0
    for e in range(4):
        side += np.hypot(q[(e + 1) % 4, 0] - q[e, 0], q[(e + 1) % 4, 1] - q[e, 1])
    side /= 4.0
    if not side >= 6.0:
        return 1, 0.0, 0.0, 0.0
    rscale = 1.0
    k = int(min(max(side / 1.25, 8.0), 60.0))
    step = 0.25
    px = np.zeros((4, k))
    py = np.zeros((4, k))
    wt = np.zeros((4, k))
    steps = np.empty(4 * k)
    prof = np.empty(64)
    absres = np.empty(k)
    lines = np.empty((4, 4))
    rms = 0.0
    contrast = 0.0
    inl = 0.0
    for _ in range(passes):
        mcx = 0.25 * (q[0, 0] + q[1, 0] + q[2, 0] + q[3, 0])
        mcy = 0.25 * (q[0, 1] + q[1, 1] + q[2, 1] + q[3, 1])
        nsteps = 0
        r_max = 0.0
        for e in range(4):
            ax, ay = q[e, 0], q[e, 1]
            dx, dy = q[(e + 1) % 4, 0] - ax, q[(e + 1) % 4, 1] - ay
            length = np.hypot(dx, dy)
            if length < 1e-9:
                return 2, 0.0, 0.0, 0.0
            nx, ny = dy / length, -dx / length
            if (ax + 0.5 * dx - mcx) * nx + (ay + 0.5 * dy - mcy) * ny < 0.0:
                nx, ny = -nx, -ny
            # The profiles must stay within the black border and the white quiet zone, one cell
            # each: the cell size across this edge (the tag's extent across it over 8).
            ox = 0.5 * (q[(e + 2) % 4, 0] + q[(e + 3) % 4, 0])
            oy = 0.5 * (q[(e + 2) % 4, 1] + q[(e + 3) % 4, 1])
            cell = abs((ox - ax) * nx + (oy - ay) * ny) / 8.0
            if radius > 0.0:
                r = min(radius, max(1.2 * cell, 1.0)) * rscale
            else:
                r = min(max(0.7 * cell, 1.0), 6.0) * rscale
            r = max(r, 1.0)
            r_max = max(r_max, r)
            half = int(np.floor(r / step + 1e-9))
            m = 2 * half + 1
            if m > 64:
                m = 63
                half = 31
            n_end = max(2, m // 6)
            for j in range(k):
                s = 0.1 + 0.8 * j / (k - 1)
                bx, by = ax + s * dx, ay + s * dy
                wt[e, j] = 0.0
                x_lo = bx - half * step * nx
                y_lo = by - half * step * ny
                x_hi = bx + half * step * nx
                y_hi = by + half * step * ny
                if not (min(x_lo, x_hi) >= 0.0 and min(y_lo, y_hi) >= 0.0
                        and max(x_lo, x_hi) < w - 1 and max(y_lo, y_hi) < h - 1):
                    return 3, 0.0, 0.0, 0.0  # an edge runs off the image (or NaN)
                for i in range(m):
                    o = (i - half) * step
                    prof[i] = _bilinear(img, bx + o * nx, by + o * ny)
                lo = 0.0
                hi = 0.0
                for i in range(n_end):
                    lo += prof[i]
                    hi += prof[m - 1 - i]
                lo /= n_end
                hi /= n_end
                if hi - lo < min_contrast:
                    continue
                level = 0.5 * (lo + hi)
                best = -1
                best_d = 1e9
                for i in range(m - 1):
                    if prof[i] < level and prof[i + 1] >= level:
                        d = abs(i + 0.5 - half)
                        if d < best_d:
                            best_d = d
                            best = i
                if best < 0:
                    continue
                frac = (level - prof[best]) / max(prof[best + 1] - prof[best], 1e-9)
                loc = (best - half) * step + frac * step
                px[e, j] = bx + loc * nx
                py[e, j] = by + loc * ny
                wt[e, j] = 1.0
                steps[nsteps] = hi - lo
                nsteps += 1
        min_keep = max(4, k // 3)
        kept = 0.0
        sq = 0.0
        for e in range(4):
            cnt = 0
            for j in range(k):
                if wt[e, j] > 0.0:
                    cnt += 1
            if cnt < min_keep:
                return 4, 0.0, 0.0, 0.0
            cx = cy = nx = ny = 0.0
            for it in range(3):
                cx, cy, nx, ny = _fit_line(px[e], py[e], wt[e], k)
                if it == 2:
                    break
                cnt = 0
                for j in range(k):
                    if wt[e, j] > 0.0:
                        absres[cnt] = abs((px[e, j] - cx) * nx + (py[e, j] - cy) * ny)
                        cnt += 1
                srt = np.sort(absres[:cnt])
                scale = 1.4826 * srt[(cnt - 1) // 2] + 0.02
                n_keep = 0
                for j in range(k):
                    if wt[e, j] > 0.0 and abs((px[e, j] - cx) * nx + (py[e, j] - cy) * ny) <= 3.0 * scale:
                        n_keep += 1
                if n_keep == cnt or n_keep < min_keep:
                    break
                for j in range(k):
                    if wt[e, j] > 0.0 and abs((px[e, j] - cx) * nx + (py[e, j] - cy) * ny) > 3.0 * scale:
                        wt[e, j] = 0.0
            lines[e, 0], lines[e, 1], lines[e, 2], lines[e, 3] = cx, cy, nx, ny
            for j in range(k):
                if wt[e, j] > 0.0:
                    res = (px[e, j] - cx) * nx + (py[e, j] - cy) * ny
                    sq += res * res
                    kept += 1.0
        moved = 0.0
        for e in range(4):
            # corner e: where edge e-1 (ending there) meets edge e (starting there)
            p = (e + 3) % 4
            n1x, n1y = lines[p, 2], lines[p, 3]
            n2x, n2y = lines[e, 2], lines[e, 3]
            b1 = n1x * lines[p, 0] + n1y * lines[p, 1]
            b2 = n2x * lines[e, 0] + n2y * lines[e, 1]
            det = n1x * n2y - n1y * n2x
            if abs(det) < 1e-3:
                return 5, 0.0, 0.0, 0.0
            x = (b1 * n2y - b2 * n1y) / det
            y = (n1x * b2 - n2x * b1) / det
            moved = max(moved, np.hypot(x - q[e, 0], y - q[e, 1]))
            out[e, 0] = x
            out[e, 1] = y
        if not moved <= 2.0 * r_max + 2.0:  # also NaN
            return 6, 0.0, 0.0, 0.0  # the lines wandered off: not this tag's edges
        for e in range(4):
            q[e, 0] = out[e, 0]
            q[e, 1] = out[e, 1]
        rms = np.sqrt(sq / max(kept, 1.0))
        contrast = np.median(steps[:nsteps])
        inl = kept / (4.0 * k)
        rscale *= 0.6
    return 0, rms, contrast, inl


def refine_quad(
    gray: np.ndarray,
    quad: np.ndarray,
    radius: float | None = None,
    passes: int = 2,
    min_contrast: float = 12.0,
) -> EdgeFit | None:
    """Refine a tag's four corners from its edges.

    Args:
        gray: (H, W) uint8 frame, undistorted (:meth:`Undistorter.frame`).
        quad: (4, 2) approximate corners of the black square, pixels, OpenCV's order; within
            about ``radius`` of the true edges.
        radius: half-length of the profiles across each edge, pixels; default: 0.7 of a tag
            cell across that edge (so a profile stays within the black border and the white quiet
            zone), at least 1 and at most 6; a given radius is capped at 1.2 cells.
        passes: refinement passes (each re-centres the profiles on the last pass's edges, with
            60 % of the radius, at least 1 px).
        min_contrast: smallest white-minus-black step (grey levels) a profile must show.

    Returns:
        The fit, or ``None`` when an edge cannot be found (too few valid profiles: the tag is
        mostly hidden, blurred away or off the image; or the lines do not form the quad).
    """
    q = np.ascontiguousarray(quad, dtype=np.float64).reshape(4, 2)
    if not np.all(np.isfinite(q)):
        return None
    out = np.empty((4, 2))
    status, rms, contrast, inl = _refine(
        gray, q, -1.0 if radius is None else float(radius), int(passes), float(min_contrast), out
    )
    if status != 0:
        return None
    side = float(np.mean(np.linalg.norm(np.roll(out, -1, axis=0) - out, axis=1)))
    return EdgeFit(out, float(rms), float(contrast), float(inl), side)


@numba.njit(cache=True, nogil=True)
def _read_cells(img, hmat, sub, vals):
    """Mean grey level of each of the 10×10 cells (black square + quiet-zone ring) through the
    homography ``hmat`` from the unit square (cell units / 8) to pixels. False if off the image."""
    h, w = img.shape
    for r in range(10):
        for c in range(10):
            acc = 0.0
            for a in range(sub):
                for b in range(sub):
                    u = (c - 1 + (b + 0.5) / sub) / 8.0
                    v = (r - 1 + (a + 0.5) / sub) / 8.0
                    z = hmat[2, 0] * u + hmat[2, 1] * v + hmat[2, 2]
                    x = (hmat[0, 0] * u + hmat[0, 1] * v + hmat[0, 2]) / z
                    y = (hmat[1, 0] * u + hmat[1, 1] * v + hmat[1, 2]) / z
                    if not (x >= 0.0 and y >= 0.0 and x < w - 1 and y < h - 1):
                        return False  # off the image (or NaN)
                    acc += _bilinear(img, x, y)
            vals[r, c] = acc / (sub * sub)
    return True


_UNIT_SQUARE = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]], dtype=np.float32)
_RING = np.ones((10, 10), bool)
_RING[1:-1, 1:-1] = False
_BORDER = np.zeros((10, 10), bool)
_BORDER[1:-1, 1:-1] = True
_BORDER[2:-2, 2:-2] = False


def read_code(gray: np.ndarray, quad: np.ndarray) -> tuple[np.ndarray, int] | None:
    """Read a tag through its corners.

    Args:
        gray: (H, W) uint8 frame (undistorted).
        quad: (4, 2) corners of the black square, pixels, OpenCV's order.

    Returns:
        ``(bits, frame_errors)``: the 6×6 data cells (1 = white) in the printed tag's orientation,
        and how many of the 28 border cells are not black plus how many of the 36 quiet-zone cells
        are not white; ``None`` if the cells fall off the image or show no contrast.
    """
    hmat = cv2.getPerspectiveTransform(_UNIT_SQUARE, np.asarray(quad, dtype=np.float32))
    vals = np.empty((10, 10))
    if not _read_cells(gray, hmat, 2, vals):
        return None
    white, black = float(np.median(vals[_RING])), float(np.median(vals[_BORDER]))
    if white - black < 12.0:
        return None
    threshold = 0.5 * (white + black)
    bits = (vals[2:-2, 2:-2] > threshold).astype(np.uint8)
    wrong = int(np.count_nonzero(vals[_BORDER] > threshold)) + int(np.count_nonzero(vals[_RING] < threshold))
    return bits, wrong


class CodeBook:
    """The tag36h11 codes: is this the expected tag, in the expected orientation?"""

    def __init__(self) -> None:
        self.dictionary = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_APRILTAG_36h11)
        self._codes: dict[int, np.ndarray] = {}

    def code(self, tag_id: int) -> np.ndarray:
        """(6, 6) uint8 bits of ``tag_id`` as printed (1 = white)."""
        if tag_id not in self._codes:
            byte_list = self.dictionary.bytesList[tag_id : tag_id + 1]
            self._codes[tag_id] = cv2.aruco.Dictionary.getBitsFromByteList(byte_list, self.dictionary.markerSize)
        return self._codes[tag_id]

    def distance(self, bits: np.ndarray, tag_id: int) -> int:
        """Hamming distance between ``bits`` (6, 6) and the code of ``tag_id`` as printed."""
        return int(np.count_nonzero(bits != self.code(tag_id)))
