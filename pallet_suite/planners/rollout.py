"""Running one episode of a planner in the teleport env, and what it produced."""
from __future__ import annotations

from dataclasses import dataclass, field

from pallet_suite.boxes import Box
from pallet_suite.envs.palletize import PalletEnv
from pallet_suite.pallet import PalletState
from pallet_suite.planners.base import Planner
from pallet_suite.scenario import Scenario


@dataclass(frozen=True)
class Ending:
    """The placement that ended an episode early: the box, its orientation, the cell it went to and
    the verdict (`{"stable": False, "reason": "infeasible"}` when no cell was allowed)."""

    box: Box
    orientation: int
    cell: tuple[int, int]
    verdict: dict


@dataclass
class EpisodeStats:
    """One episode's outcome; `frames` holds the pallet after every step when recorded."""

    seed: int
    reward: float
    length: int
    utilization: float
    placed: int
    end_reason: str | None
    truncated: bool
    frames: list[PalletState] = field(default_factory=list)
    ending: Ending | None = None

    def as_dict(self) -> dict:
        return {"seed": self.seed, "reward": self.reward, "length": self.length, "utilization": self.utilization,
                "placed": self.placed, "end_reason": self.end_reason, "truncated": self.truncated}


def run_episode(env_or_scenario: PalletEnv | Scenario, planner: Planner, seed: int, mask: str = "heuristic",
                record: bool = False, **env_kwargs) -> EpisodeStats:
    """Play one episode: reset env and planner with `seed`, step until it ends or is truncated.

    Given a Scenario, a PalletEnv is built with `mask` and `env_kwargs`; given an env, both are ignored.
    """
    env = env_or_scenario if isinstance(env_or_scenario, PalletEnv) else PalletEnv(
        scenario=env_or_scenario, mask=mask, **env_kwargs)
    env.reset(seed=seed)
    planner.reset(seed)
    orientations = env.scenario.orientations
    total, length, info = 0.0, 0, {"end_reason": None}
    frames = [env.state.copy()] if record else []
    terminated = truncated = False
    ending = None
    while not (terminated or truncated):
        placement = planner.plan(env.planning_state())
        action = (placement.slot, orientations.index(placement.orientation), *placement.cell)
        box = env.sequence.buffer[placement.slot]
        _, reward, terminated, truncated, info = env.step(action)
        if info["end_reason"] in ("unstable", "infeasible") and box is not None:
            ending = Ending(box, placement.orientation, tuple(info["used_cell"] or placement.cell),
                            info["verdict"] or {"stable": False, "reason": info["end_reason"]})
        total += reward
        length += 1
        if record:
            frames.append(env.state.copy())
    return EpisodeStats(seed, total, length, env.state.utilization, len(env.state.placed), info["end_reason"],
                        truncated, frames, ending)
