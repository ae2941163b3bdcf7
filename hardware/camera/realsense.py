"""Frames from an Intel RealSense through pyrealsense2 (optional extra `[realsense]`): live or a .bag/.db3 recording.

Intrinsics come from the colour stream's profile; depth is aligned to colour and given in metres.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from pallet_suite.hardware.camera.base import Frame, FrameSource, Intrinsics
from pallet_suite.hardware.errors import CameraError

RECORDING_SUFFIXES = (".bag", ".db3")


def _import_rs():
    try:
        import pyrealsense2 as rs
    except ImportError as exc:
        raise CameraError(f"the RealSense camera needs pyrealsense2 (pip install pallet_suite[realsense]): {exc}") \
            from None
    return rs


class RealSenseSource(FrameSource):
    """A RealSense device (`recording=None`) or a recording played back without a device."""

    def __init__(self, recording: str | None = None, width: int = 640, height: int = 480, fps: int = 30,
                 depth: bool = True, timeout_ms: int = 2000) -> None:
        rs = _import_rs()
        self.timeout_ms = timeout_ms
        self.pipeline = rs.pipeline()
        config = rs.config()
        if recording is not None:
            if Path(recording).suffix.lower() not in RECORDING_SUFFIXES or not Path(recording).is_file():
                raise CameraError(f"RealSense recording must be an existing .bag or .db3 file, got {recording}")
            config.enable_device_from_file(recording, repeat_playback=False)
        else:
            config.enable_stream(rs.stream.color, width, height, rs.format.bgr8, fps)
            if depth:
                config.enable_stream(rs.stream.depth, width, height, rs.format.z16, fps)
        try:
            profile = self.pipeline.start(config)
        except RuntimeError as exc:
            raise CameraError(f"cannot start RealSense {'playback' if recording else 'device'}: {exc}") from None
        if recording is not None:
            profile.get_device().as_playback().set_real_time(False)
        self.align = rs.align(rs.stream.color)
        self.depth_scale = profile.get_device().first_depth_sensor().depth_scale if depth else None
        stream = profile.get_stream(rs.stream.color).as_video_stream_profile().get_intrinsics()
        self.intrinsics = Intrinsics(stream.width, stream.height, stream.fx, stream.fy, stream.ppx, stream.ppy,
                                     tuple(float(k) for k in stream.coeffs))

    def read(self) -> Frame:
        try:
            frames = self.pipeline.wait_for_frames(self.timeout_ms)
        except RuntimeError:
            raise CameraError("no more RealSense frames (end of recording or device timeout)") from None
        frames = self.align.process(frames)
        color = frames.get_color_frame()
        if not color:
            raise CameraError("RealSense frame set has no colour frame")
        depth = None
        depth_frame = frames.get_depth_frame()
        if depth_frame and self.depth_scale is not None:
            depth = np.asanyarray(depth_frame.get_data()).astype(np.float32) * self.depth_scale
        return Frame(np.asanyarray(color.get_data()).copy(), self.intrinsics, depth, color.get_timestamp() / 1000.0)

    def close(self) -> None:
        self.pipeline.stop()
