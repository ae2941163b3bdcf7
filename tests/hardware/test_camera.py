"""Frame sources: OpenCV VideoCapture on an image pattern and a video file, RealSense (skipped without pyrealsense2)."""
from __future__ import annotations

import importlib.util

import cv2
import numpy as np
import pytest

from pallet_suite.hardware.camera.base import Intrinsics
from pallet_suite.hardware.camera.opencv import VideoCaptureSource
from pallet_suite.hardware.camera.synthetic import SyntheticCamera, TagPlacement
from pallet_suite.hardware.deploy import camera_intrinsics, open_camera
from pallet_suite.hardware.errors import CameraError
from pallet_suite.hardware.tags.detect import TagDetector


@pytest.fixture
def recorded(tmp_path, calibration, registry):
    """Three synthetic frames of tags 1, 2, 3 written as frame_0000.png ... and the poses drawn."""
    camera = SyntheticCamera(camera_intrinsics(calibration), registry.tag_size, seed=1)
    rotation = np.diag([1.0, -1.0, -1.0])
    for i, tag_id in enumerate((1, 2, 3)):
        camera.scene = [TagPlacement(tag_id, rotation, np.array([0.01 * i, 0.0, 0.5]))]
        cv2.imwrite(str(tmp_path / f"frame_{i:04d}.png"), camera.read().color)
    return tmp_path


def test_image_pattern_frames_carry_calibrated_intrinsics(recorded, calibration, registry):
    intrinsics = camera_intrinsics(calibration)
    detector = TagDetector(registry.tag_size)
    with VideoCaptureSource(str(recorded / "frame_%04d.png"), intrinsics) as source:
        frames = list(source)
    assert len(frames) == 3 and all(f.intrinsics == intrinsics and f.depth is None for f in frames)
    seen = [detector.detect(f) for f in frames]
    assert [d[0].tag_id for d in seen] == [1, 2, 3]
    assert all(abs(d[0].translation[2] - 0.5) < 0.01 for d in seen)


def test_video_file_source(recorded, calibration):
    path = recorded / "clip.avi"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 10, (640, 480))
    for i in range(3):
        writer.write(cv2.imread(str(recorded / f"frame_{i:04d}.png")))
    writer.release()
    source = open_camera(str(path), calibration, None, 0)
    assert isinstance(source, VideoCaptureSource)
    assert source.read().color.shape == (480, 640, 3)
    source.close()


def test_wrong_frame_size_and_missing_file_are_refused(recorded, tmp_path):
    small = Intrinsics(320, 240, 300.0, 300.0, 160.0, 120.0)
    with VideoCaptureSource(str(recorded / "frame_%04d.png"), small) as source:
        with pytest.raises(CameraError, match="640x480 but the intrinsics are for 320x240"):
            source.read()
    with pytest.raises(CameraError, match="cannot open video source"):
        VideoCaptureSource(str(tmp_path / "missing.mp4"), small)


def test_realsense_without_the_package_is_a_clear_error():
    if importlib.util.find_spec("pyrealsense2") is not None:
        pytest.skip("pyrealsense2 is installed")
    from pallet_suite.hardware.camera.realsense import RealSenseSource

    with pytest.raises(CameraError, match="needs pyrealsense2"):
        RealSenseSource()


def test_realsense_recording_must_exist(tmp_path):
    pytest.importorskip("pyrealsense2")
    from pallet_suite.hardware.camera.realsense import RealSenseSource

    with pytest.raises(CameraError, match=".bag or .db3"):
        RealSenseSource(str(tmp_path / "missing.bag"))
