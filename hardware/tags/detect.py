"""AprilTag 36h11 detection with `cv2.aruco.ArucoDetector`, corners refined on the tag's edges, pose by
`solvePnP` (IPPE_SQUARE, then Levenberg-Marquardt on the reprojection error).

The default corner refinement, `"edges"`, fits each of the four border edges as a line through the
gradient centroids of intensity profiles across it (bilinear samples); the corners are the lines'
intersections, seeded by OpenCV's subpixel corners. Chosen by measurement on synthetic 640x480
frames of a 100 mm tag (tests/hardware/test_tags.py, `pallet bench hardware`): at 0.5-1.5 m,
20 poses, clean / noisy (3 grey levels, blur 1 px), median position and rotation p90:
  edges     0.016 / 0.041 mm, 0.04 / 0.19 deg  (corner error 0.008 px rms at ~0.7 m)
  apriltag  0.30 / 0.51 mm,   0.72 / 1.38 deg  (OpenCV's AprilTag refinement)
  subpix    3.2 / 7.0 mm,     1.2 / 1.2 deg
Seeding the fit with AprilTag corners gives the same accuracy at about ten times the time on noisy
frames (144 vs 12 ms per 640x480 frame, loaded 2-core machine). The AprilTag code puts pixel centres
at +0.5 where OpenCV and the camera calibration put them at 0 (measured: a constant +0.42 px offset,
0.7 mm of position), so `"apriltag"` corners are moved by -0.5 px. Edges are fitted as straight lines
in the raw image: exact without lens distortion, close for a small tag under mild distortion.
"""
from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from pallet_suite.hardware.camera.base import Frame
from pallet_suite.hardware.camera.synthetic import tag_corners


REFINEMENTS = {"edges": cv2.aruco.CORNER_REFINE_SUBPIX, "apriltag": cv2.aruco.CORNER_REFINE_APRILTAG,
               "subpix": cv2.aruco.CORNER_REFINE_SUBPIX, "none": cv2.aruco.CORNER_REFINE_NONE}
APRILTAG_PIXEL_CENTRE = 0.5   # px: where the AprilTag code puts a pixel's centre (OpenCV: 0)
EDGE_SAMPLES = 40             # intensity profiles across each edge
EDGE_SPAN = (0.12, 0.88)      # part of the edge sampled (near the corners two edges mix)
EDGE_REACH_PX = 3.0           # half-length of a profile, at most half a tag bit
EDGE_STEP_PX = 0.25           # spacing of the samples along a profile
EDGE_ITERATIONS = 2           # refits, each from the previous corners
MAX_CORNER_SHIFT_PX = 1.5     # a refined corner further than this from the quad's is a failed fit
TAG_BITS = 8                  # 36h11: 6 x 6 data bits inside a one-bit black border


@dataclass(frozen=True)
class Detection:
    """One tag: id, image corners (4 x 2, ArUco order), pose in the camera frame and reprojection error (px)."""

    tag_id: int
    corners: np.ndarray
    rotation: np.ndarray
    translation: np.ndarray
    reprojection_error: float


def _edge_line(gray: np.ndarray, a: np.ndarray, b: np.ndarray, centre: np.ndarray,
               reach: float) -> tuple[np.ndarray, np.ndarray]:
    """(point, unit direction) of the dark-to-bright edge near segment a-b (the tag's inside towards `centre`)."""
    along = (b - a) / np.linalg.norm(b - a)
    normal = np.array([-along[1], along[0]])
    if np.dot(centre - (a + b) / 2, normal) > 0:
        normal = -normal  # pointing out of the tag: from the black border to the white quiet zone
    ts = np.linspace(*EDGE_SPAN, EDGE_SAMPLES)
    offsets = np.arange(-reach, reach + 1e-9, EDGE_STEP_PX)
    bases = a + ts[:, None] * (b - a)
    points = (bases[:, None, :] + offsets[None, :, None] * normal).astype(np.float32)
    profiles = cv2.remap(gray, points[..., 0], points[..., 1], cv2.INTER_LINEAR).astype(np.float64)
    rise = np.gradient(profiles, axis=1).clip(min=0.0)
    weight = rise.sum(axis=1)
    keep = weight > 1e-6
    shift = (rise[keep] * offsets).sum(axis=1) / weight[keep]
    edge = bases[keep] + shift[:, None] * normal
    vx, vy, x0, y0 = cv2.fitLine(edge.astype(np.float32), cv2.DIST_L2, 0, 0.01, 0.01).ravel()
    return np.array([x0, y0], dtype=np.float64), np.array([vx, vy], dtype=np.float64)


def _intersection(first: tuple[np.ndarray, np.ndarray], second: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
    (p, u), (q, v) = first, second
    s = np.linalg.solve(np.column_stack([u, -v]), q - p)
    return p + s[0] * u


def refine_on_edges(gray: np.ndarray, corners: np.ndarray) -> np.ndarray:
    """Corners (4 x 2, OpenCV pixel convention) as the intersections of the four fitted border edges;
    the given corners back when a fit fails (a degenerate edge, or a corner that would move too far)."""
    image = gray.astype(np.float32)
    side = float(np.mean(np.linalg.norm(corners - np.roll(corners, 1, axis=0), axis=1)))
    reach = min(EDGE_REACH_PX, side / TAG_BITS / 2)
    refined = corners
    try:
        for _ in range(EDGE_ITERATIONS):
            centre = refined.mean(axis=0)
            lines = [_edge_line(image, refined[i], refined[(i + 1) % 4], centre, reach) for i in range(4)]
            refined = np.array([_intersection(lines[i - 1], lines[i]) for i in range(4)])
    except (np.linalg.LinAlgError, cv2.error):
        return corners
    if not np.all(np.isfinite(refined)) or np.max(np.linalg.norm(refined - corners, axis=1)) > MAX_CORNER_SHIFT_PX:
        return corners
    return refined


class TagDetector:
    """Finds AprilTags of side `tag_size` (m) in frames and solves each one's pose."""

    def __init__(self, tag_size: float, dictionary: int = cv2.aruco.DICT_APRILTAG_36h11,
                 refinement: str = "edges") -> None:
        if refinement not in REFINEMENTS:
            raise ValueError(f"corner refinement must be one of {', '.join(REFINEMENTS)}, got {refinement!r}")
        self.tag_size = tag_size
        self.refinement = refinement
        params = cv2.aruco.DetectorParameters()
        params.cornerRefinementMethod = REFINEMENTS[refinement]
        if REFINEMENTS[refinement] == cv2.aruco.CORNER_REFINE_SUBPIX:
            params.cornerRefinementWinSize = 3
            params.cornerRefinementMaxIterations = 50
            params.cornerRefinementMinAccuracy = 0.01
        self.detector = cv2.aruco.ArucoDetector(cv2.aruco.getPredefinedDictionary(dictionary), params)
        self.object_points = tag_corners(tag_size)

    def _corners(self, gray: np.ndarray, found: np.ndarray) -> np.ndarray:
        """The detector's corners of one tag in OpenCV's pixel convention, refined as `refinement` says."""
        corners = found.reshape(4, 2).astype(np.float64)
        if self.refinement == "apriltag":
            corners = corners - APRILTAG_PIXEL_CENTRE
        if self.refinement == "edges":
            corners = refine_on_edges(gray, corners)
        return corners

    def detect(self, frame: Frame) -> list[Detection]:
        """All tags in the frame with their poses (an empty list when there is none)."""
        gray = cv2.cvtColor(frame.color, cv2.COLOR_BGR2GRAY) if frame.color.ndim == 3 else frame.color
        corners, ids, _ = self.detector.detectMarkers(gray)
        if ids is None or len(ids) == 0:
            return []
        matrix, coefficients = frame.intrinsics.matrix, frame.intrinsics.coefficients
        detections = []
        for found, tag_id in zip(corners, ids.reshape(-1)):
            image_points = self._corners(gray, found)
            ok, rvec, tvec = cv2.solvePnP(self.object_points, image_points, matrix, coefficients,
                                          flags=cv2.SOLVEPNP_IPPE_SQUARE)
            if not ok:
                continue
            rvec, tvec = cv2.solvePnPRefineLM(self.object_points, image_points, matrix, coefficients, rvec, tvec)
            projected, _ = cv2.projectPoints(self.object_points, rvec, tvec, matrix, coefficients)
            error = float(np.sqrt(np.mean(np.sum((projected.reshape(4, 2) - image_points) ** 2, axis=1))))
            detections.append(Detection(int(tag_id), image_points, cv2.Rodrigues(rvec)[0], tvec.reshape(3), error))
        return detections
