"""The work cell: robosuite's empty floor plus a pallet and a buffer (infeed) table.

The pallet's top surface uses the friction and colour of the shared scene's pallet top, so boxes
meet the same floor as in the teleport oracle.
"""
from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np
from robosuite.models.arenas import Arena
from robosuite.utils.mjcf_utils import xml_path_completion

from pallet_suite.physics.scene import PALLET_FRICTION, PALLET_RGBA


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
    """Floor, a pallet whose (0, 0) corner sits at `pallet_origin` and a buffer table.

    `pallet_origin` is the world position of the pallet's (x=0, y=0) corner on its top face: the
    teleport oracle's frame. `table_center`/`table_half_size` give the buffer table's top face.
    """

    def __init__(self, pallet_origin, pallet_size_m, table_center, table_half_size) -> None:
        super().__init__(xml_path_completion("arenas/empty_arena.xml"))
        self.pallet_origin = np.asarray(pallet_origin, dtype=float)
        self.pallet_size_m = np.asarray(pallet_size_m, dtype=float)
        self.table_center = np.asarray(table_center, dtype=float)
        self.table_half_size = np.asarray(table_half_size, dtype=float)
        half = np.array([*self.pallet_size_m / 2, self.pallet_origin[2] / 2])
        centre = np.array([*(self.pallet_origin[:2] + self.pallet_size_m / 2), self.pallet_origin[2] / 2])
        self.worldbody.append(ET.Element("geom", name="pallet", type="box", size=_vec(half), pos=_vec(centre),
                                         friction=PALLET_FRICTION, rgba=PALLET_RGBA, group="1"))
        # A camera that sees the robot, the pallet and the buffer table ("cellview").
        eye = np.array([1.9, -1.3, 2.0])
        self.worldbody.append(ET.Element("camera", name="cellview", mode="fixed", pos=_vec(eye),
                                         xyaxes=_vec(look_at_xyaxes(eye, [0.35, 0.1, 0.8]))))
        th = self.table_half_size
        tc = self.table_center
        self.worldbody.append(ET.Element("geom", name="buffer_table", type="box",
                                         size=_vec([th[0], th[1], tc[2] / 2]), pos=_vec([tc[0], tc[1], tc[2] / 2]),
                                         friction=PALLET_FRICTION, rgba="0.35 0.35 0.4 1", group="1"))
