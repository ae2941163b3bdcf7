"""The arena's "cellview" camera (the default of `--video` and `pallet replay`) frames the pallet and its pile."""
from __future__ import annotations

import numpy as np
import pytest

import pallet_suite  # noqa: F401  (registers the task lazily)

robosuite = pytest.importorskip("robosuite")


def _pixel(model, data, camera: int, point, width: int, height: int) -> tuple[float, float]:
    """Where a world point lands in `camera`'s image, as (column, row) in pixels."""
    rel = np.asarray(point) - data.cam_xpos[camera]
    local = data.cam_xmat[camera].reshape(3, 3).T @ rel  # camera frame: x right, y up, looking along -z
    focal = (height / 2) / np.tan(np.radians(model.cam_fovy[camera]) / 2)
    assert local[2] < 0, "the point is behind the camera"
    return width / 2 + focal * local[0] / -local[2], height / 2 - focal * local[1] / -local[2]


def test_cellview_frames_the_pallet_the_pile_and_the_buffer():
    env = robosuite.make("Palletize", robots="UR5e", preset="real")
    env.reset()
    model, data = env.sim.model._model, env.sim.data._data
    camera = model.camera("cellview").id
    width, height = 640, 480
    origin, (length, breadth) = env.pallet_origin, env.model.mujoco_arena.pallet_size_m
    pile = env.scenario.max_height * env.scenario.metres_per_unit
    top_centre = origin + [length / 2, breadth / 2, 0.0]
    u, v = _pixel(model, data, camera, top_centre, width, height)
    assert 0.3 * width < u < 0.7 * width and 0.35 * height < v < 0.85 * height  # the pallet top near the middle
    corners = np.array([_pixel(model, data, camera, origin + [x, y, z], width, height)
                        for x in (0, length) for y in (0, breadth) for z in (0.0, pile)])
    slot = _pixel(model, data, camera, env.slot_positions[0], width, height)
    for u, v in [*corners, slot]:  # the whole pile's volume and the infeed slot in the frame
        assert 0 <= u <= width and 0 <= v <= height
    assert np.ptp(corners[:, 0]) > 0.4 * width  # and the pile is big in it (the camera before: 36 %)
