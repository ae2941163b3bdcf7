"""Whether the arm's links stay clear of the boxes already on the pallet through a pick and place.

The planners and the stability oracle know boxes, not arms. A placement next to a tall stack can be
stable and solvable by IK and still bring the forearm down onto that stack. robosuite shows this
with the UR5e (docs/robosuite.md). Before a placement's moves are commanded, every joint path
between its waypoints is sampled, and the arm model's collision geometry is tested against the
pile's boxes. The cell refuses a placement that would touch the pile instead of pushing a stack
over.

Only the arm's links are modelled. The suction tool and the carried box are not, since the tool
is meant to touch the box it holds and the box is meant to touch the pile when it lands.
"""
from __future__ import annotations

import math
from typing import Sequence

import mujoco
import numpy as np

from pallet_suite.hardware.motion.arm_model import robosuite_robot_xml
from pallet_suite.hardware.motion.calibration import Calibration
from pallet_suite.hardware.motion.plan import Waypoint
from pallet_suite.pallet import PlacedBox

PILE_GEOM_PREFIX = "pile_"


def _collision_spec(robot: str) -> mujoco.MjSpec:
    """The arm's MJCF with its collision geometry only: no visual geoms, no meshes they alone use.
    A model is compiled for every placement, between two moves of the drives, so it must be quick."""
    spec = mujoco.MjSpec.from_file(str(robosuite_robot_xml(robot)))
    for geom in list(spec.geoms):
        if geom.contype == 0 and geom.conaffinity == 0:
            spec.delete(geom)
    used = {geom.meshname for geom in spec.geoms}
    for mesh in list(spec.meshes):
        if mesh.name not in used:
            spec.delete(mesh)
    return spec


class PileClearance:
    """Tests joint paths of the calibrated arm against the boxes of a pile, `margin` metres apart at least."""

    def __init__(self, calibration: Calibration, margin: float = 0.005, step: float = math.radians(2.0)) -> None:
        """`step`: largest joint change (rad) between two sampled configurations of a path."""
        self.calibration, self.margin, self.step = calibration, margin, step
        self._arm = _collision_spec(calibration.robot)
        self._arm.compile()  # the first compile processes the meshes; later copies compile in ~5 ms

    def _model(self, pile: Sequence[PlacedBox]) -> mujoco.MjModel:
        """The arm with one static box geom per pile box (colliding with the arm's links only)."""
        cal = self.calibration
        spec = self._arm.copy()
        half_turn = cal.pallet.yaw / 2
        for index, box in enumerate(pile):
            x, y, z = box.cell
            lx, ly, lz = box.extent
            centre = np.array([x + lx / 2, y + ly / 2, z + lz / 2]) * cal.metres_per_cell
            spec.worldbody.add_geom(name=f"{PILE_GEOM_PREFIX}{index}", type=mujoco.mjtGeom.mjGEOM_BOX,
                                    size=np.array([lx, ly, lz]) * cal.metres_per_cell / 2,
                                    pos=cal.pallet.to_base(centre),
                                    quat=[math.cos(half_turn), 0.0, 0.0, math.sin(half_turn)],
                                    contype=0, conaffinity=1, margin=self.margin)
        return spec.compile()

    def first_contact(self, pile: Sequence[PlacedBox], start: np.ndarray, waypoints: Sequence[Waypoint]) -> str | None:
        """The first sampled configuration, from `start` through each waypoint's joint target in turn,
        that brings an arm link within the margin of a pile box, as "<link> would touch the box at
        cell (x, y, z) moving to '<waypoint>'"; None when the whole path keeps clear."""
        if not pile:
            return None
        model = self._model(pile)
        data = mujoco.MjData(model)
        adr = model.jnt_qposadr[:len(start)]
        previous = np.asarray(start, dtype=float)
        for waypoint in waypoints:
            count = max(1, math.ceil(float(np.abs(waypoint.q - previous).max()) / self.step))
            for k in range(1, count + 1):
                data.qpos[adr] = previous + (waypoint.q - previous) * (k / count)
                mujoco.mj_kinematics(model, data)
                mujoco.mj_collision(model, data)
                hit = self._pile_contact(model, data, pile)
                if hit is not None:
                    link, box = hit
                    return f"{link} would touch the box at cell {tuple(box.cell)} moving to '{waypoint.name}'"
            previous = waypoint.q
        return None

    @staticmethod
    def _pile_contact(model: mujoco.MjModel, data: mujoco.MjData,
                      pile: Sequence[PlacedBox]) -> tuple[str, PlacedBox] | None:
        """(arm link name, pile box) of the first contact between the two, if any."""
        for k in range(data.ncon):
            names = [model.geom(g).name for g in (data.contact[k].geom1, data.contact[k].geom2)]
            pile_side = [n.startswith(PILE_GEOM_PREFIX) for n in names]
            if pile_side[0] != pile_side[1]:
                arm_geom = data.contact[k].geom2 if pile_side[0] else data.contact[k].geom1
                box_name = names[0] if pile_side[0] else names[1]
                link = model.body(model.geom_bodyid[arm_geom]).name
                return link, pile[int(box_name[len(PILE_GEOM_PREFIX):])]
        return None
