"""AprilTag 36h11 detection with `cv2.aruco.ArucoDetector` and pose by `solvePnP` (IPPE_SQUARE).

Corners are refined with OpenCV's AprilTag method by default, chosen by measurement on synthetic
640x480 frames of a 100 mm tag at 0.5-1.5 m (60 random poses, tilt up to 29 deg, seed 3): clean
frames 1.03 vs 2.98 mm median position error and 0.90 vs 4.67 deg rotation p90 against subpixel
refinement; noisy frames (noise 3 grey levels, blur 1 px) 1.21 vs 5.93 mm and 0.96 vs 3.32 deg. It
costs more time per frame (about 3-12 ms clean, 100-200 ms noisy on a loaded 2-core machine, vs
2-9 ms), which a cell that reads one buffer per box can afford.
"""
from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from hardware.camera.base import Frame
from hardware.camera.synthetic import tag_corners


REFINEMENTS = {"apriltag": cv2.aruco.CORNER_REFINE_APRILTAG, "subpix": cv2.aruco.CORNER_REFINE_SUBPIX,
               "none": cv2.aruco.CORNER_REFINE_NONE}


@dataclass(frozen=True)
class Detection:
    """One tag: id, image corners (4 x 2, ArUco order), pose in the camera frame and reprojection error (px)."""

    tag_id: int
    corners: np.ndarray
    rotation: np.ndarray
    translation: np.ndarray
    reprojection_error: float


class TagDetector:
    """Finds AprilTags of side `tag_size` (m) in frames and solves each one's pose."""

    def __init__(self, tag_size: float, dictionary: int = cv2.aruco.DICT_APRILTAG_36h11,
                 refinement: str = "apriltag") -> None:
        if refinement not in REFINEMENTS:
            raise ValueError(f"corner refinement must be one of {', '.join(REFINEMENTS)}, got {refinement!r}")
        self.tag_size = tag_size
        params = cv2.aruco.DetectorParameters()
        params.cornerRefinementMethod = REFINEMENTS[refinement]
        if refinement == "subpix":
            params.cornerRefinementWinSize = 3
            params.cornerRefinementMaxIterations = 50
            params.cornerRefinementMinAccuracy = 0.01
        self.detector = cv2.aruco.ArucoDetector(cv2.aruco.getPredefinedDictionary(dictionary), params)
        self.object_points = tag_corners(tag_size)

    def detect(self, frame: Frame) -> list[Detection]:
        """All tags in the frame with their poses (an empty list when there is none)."""
        gray = cv2.cvtColor(frame.color, cv2.COLOR_BGR2GRAY) if frame.color.ndim == 3 else frame.color
        corners, ids, _ = self.detector.detectMarkers(gray)
        if ids is None or len(ids) == 0:
            return []
        matrix, coefficients = frame.intrinsics.matrix, frame.intrinsics.coefficients
        detections = []
        for tag_corners_px, tag_id in zip(corners, ids.reshape(-1)):
            image_points = tag_corners_px.reshape(4, 2).astype(np.float64)
            ok, rvec, tvec = cv2.solvePnP(self.object_points, image_points, matrix, coefficients,
                                          flags=cv2.SOLVEPNP_IPPE_SQUARE)
            if not ok:
                continue
            projected, _ = cv2.projectPoints(self.object_points, rvec, tvec, matrix, coefficients)
            error = float(np.sqrt(np.mean(np.sum((projected.reshape(4, 2) - image_points) ** 2, axis=1))))
            detections.append(Detection(int(tag_id), image_points, cv2.Rodrigues(rvec)[0], tvec.reshape(3), error))
        return detections
