"""MJCF models of the Palletize task: crushable boxes, the pallet/buffer arena and the suction gripper."""
from pallet_suite.arm.models.arena import PalletArena
from pallet_suite.arm.models.boxes import CrushableBox
from pallet_suite.arm.models.suction import SuctionGripper

__all__ = ["PalletArena", "CrushableBox", "SuctionGripper"]
