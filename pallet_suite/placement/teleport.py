"""The teleport target: the gymnasium env drops each box where the planner (projected by the env's mask,
and by the arm's reach where the scenario names one) puts it, and the stability oracle judges it."""
from __future__ import annotations

from pallet_suite.envs.palletize import PalletEnv
from pallet_suite.pallet import PalletState
from pallet_suite.physics.transport import TRANSPORT_UNSAFE
from pallet_suite.placement.target import Step, Target
from pallet_suite.planners.base import Placement, PlanningState


class TeleportTarget(Target):
    """`PalletEnv` as a placement target; `record` keeps the pallet after every step in `frames`."""

    name = "teleport"
    projects = True

    def __init__(self, env: PalletEnv, record: bool = False) -> None:
        self.env, self.record = env, record
        self.frames: list[PalletState] = []
        self._truncated = False
        self._info: dict = {}

    def begin(self, seed: int) -> None:
        self.env.reset(seed=seed)
        self._truncated, self._done = False, False
        self.frames = [self.env.state.copy()] if self.record else []

    def state(self) -> PlanningState | None:
        return None if self._done else self.env.planning_state()

    def carry_out(self, placement: Placement) -> Step:
        env = self.env
        action = (placement.slot, env.scenario.orientations.index(placement.orientation), *placement.cell)
        box = env.sequence.buffer[placement.slot]
        _, reward, terminated, truncated, info = env.step(action)
        self._truncated, self._info = truncated, info
        if self.record:
            self.frames.append(env.state.copy())
        end = info["end_reason"]
        self._done = terminated
        if end == "success":
            end = None  # the loop sees the last box placed: state() says there is nothing left
        verdict = info["verdict"]
        placed = end in (None, TRANSPORT_UNSAFE) and verdict is not None  # an unsafe pile's last box is down
        return Step(placed=placed, end=end, reward=reward,
                    teleport_stable=None if verdict is None else bool(verdict["stable"]),
                    row={"box": None if box is None else box.to_dict(), "chosen_cell": list(info["chosen_cell"]),
                         "used_cell": None if info["used_cell"] is None else list(info["used_cell"]),
                         "verdict": verdict, "unreachable_skipped": info["unreachable_skipped"],
                         "orientation": placement.orientation, "slot": placement.slot})

    def truncated(self) -> bool:
        return self._truncated and not self._done

    @property
    def pallet(self) -> PalletState:
        return self.env.state

    def boxes_total(self) -> int:
        return len(self.env.episode_scenario.boxes)

