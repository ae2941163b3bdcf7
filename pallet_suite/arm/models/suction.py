"""A suction-cup gripper without fingers, registered with robosuite's gripper factory.

Why suction: the scenario's boxes are 4-12 in (10-30 cm) on a side, wider than the Panda hand
(~8 cm) or a Robotiq 140 (~14 cm) opens, and real palletizers hold cartons by vacuum. The cup is
visual only; the Palletize task models the vacuum as a MuJoCo weld equality between the eef body
and the box, switched on at runtime (`data.eq_active`) when the cup face is on the box top.
"""
from __future__ import annotations

from pathlib import Path

from robosuite.models.grippers import GRIPPER_MAPPING
from robosuite.models.grippers.gripper_model import GripperModel

ASSET = Path(__file__).resolve().parent / "assets" / "suction_gripper.xml"


class SuctionGripper(GripperModel):
    """Vacuum cup; no actuated joints (dof 0). The grip command is the task's own action channel."""

    def __init__(self, idn=0) -> None:
        super().__init__(str(ASSET), idn=idn)

    def format_action(self, action):
        return action

    @property
    def init_qpos(self):
        return None

    @property
    def _important_geoms(self) -> dict:
        return {"left_finger": [], "right_finger": [], "left_fingerpad": [], "right_fingerpad": []}


GRIPPER_MAPPING.setdefault("SuctionGripper", SuctionGripper)
