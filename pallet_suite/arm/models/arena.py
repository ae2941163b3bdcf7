"""The work cell: robosuite's empty floor plus a pallet and one buffer (infeed) table per slot.

The pallet's top surface uses the friction and colour of the shared scene's pallet top, so boxes
meet the same floor as in the teleport oracle. Where the pallet and the slots stand is the task's
layout (the cell geometry, `pallet_suite.arm.environments.palletize`); the arena only builds them.
"""
from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np
from robosuite.models.arenas import Arena
from robosuite.utils.mjcf_utils import xml_path_completion

from pallet_suite.physics.scene import PALLET_FRICTION, PALLET_RGBA, PALLET_TOP_FRICTION, friction_attr

# "cellview", the default camera of `--video` and `pallet replay`: beyond the pallet's (+x, -y) corner, looking
# down about 50 deg at a point above the pallet top, a fifth of the way to the buffer: the pile's whole volume
# spans 45 % of a 4:3 frame's width (the camera before this one: 36 %), the arm and the infeed table behind it.
CAMERA_OFFSET = np.array([0.8, -0.8, 1.8])   # m, from the centre of the pallet's top face
CAMERA_AIM = (0.2, 0.3)                      # share of the way to the buffer slots; height above the top (m)


def look_at_xyaxes(pos, target) -> np.ndarray:
    """MuJoCo camera `xyaxes` (right, up) for a camera at `pos` looking at `target`, z up."""
    forward = np.asarray(target, float) - np.asarray(pos, float)
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    return np.concatenate([right, np.cross(right, forward)])


def _vec(values) -> str:
    return " ".join(f"{float(v):.6g}" for v in values)


class PalletArena(Arena):
    """Floor, a pallet whose (0, 0) corner sits at `pallet_origin` and a table under each buffer slot.

    `pallet_origin` is the world position of the pallet's (x=0, y=0) corner on its top face: the
    teleport oracle's frame. `slot_positions` are the world positions where an arriving box's bottom
    centre rests; each gets a table `table_half_size` (m, along the slot's own axes) either side, turned by
    its slot's yaw (`slot_yaws`, rad), its top at the slot.
    """

    def __init__(self, pallet_origin, pallet_size_m, slot_positions, table_half_size, slot_yaws,
                 pallet_friction: float = PALLET_TOP_FRICTION) -> None:
        """`pallet_friction`: the scenario's box-pallet coefficient; the pallet outranks the boxes (`priority`), so
        it governs their contacts with the pallet, as in the teleport scene."""
        super().__init__(xml_path_completion("arenas/empty_arena.xml"))
        self.pallet_origin = np.asarray(pallet_origin, dtype=float)
        self.pallet_size_m = np.asarray(pallet_size_m, dtype=float)
        self.slot_positions = np.asarray(slot_positions, dtype=float).reshape(-1, 3)
        half = np.array([*self.pallet_size_m / 2, self.pallet_origin[2] / 2])
        centre = np.array([*(self.pallet_origin[:2] + self.pallet_size_m / 2), self.pallet_origin[2] / 2])
        self.worldbody.append(ET.Element("geom", name="pallet", type="box", size=_vec(half), pos=_vec(centre),
                                         friction=friction_attr(pallet_friction), priority="1", rgba=PALLET_RGBA,
                                         group="1"))
        # A camera that frames the pallet and its pile, with the robot and the buffer tables ("cellview").
        top = np.array([*centre[:2], self.pallet_origin[2]])
        share, lift = CAMERA_AIM
        focus = (1 - share) * top + share * self.slot_positions.mean(axis=0) + [0.0, 0.0, lift]
        eye = top + CAMERA_OFFSET
        self.worldbody.append(ET.Element("camera", name="cellview", mode="fixed", pos=_vec(eye),
                                         xyaxes=_vec(look_at_xyaxes(eye, focus))))
        half_x, half_y = (float(h) for h in table_half_size)
        for k, (slot, yaw) in enumerate(zip(self.slot_positions, slot_yaws)):
            self.worldbody.append(ET.Element("geom", name=f"buffer_table{k}", type="box",
                                             size=_vec([half_x, half_y, slot[2] / 2]),
                                             pos=_vec([slot[0], slot[1], slot[2] / 2]),
                                             quat=_vec([np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)]),
                                             friction=PALLET_FRICTION, rgba="0.35 0.35 0.4 1", group="1"))
