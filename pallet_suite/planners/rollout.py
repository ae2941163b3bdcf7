"""One episode of a planner in the teleport env (through the placement loop), and what it produced."""
from __future__ import annotations

from dataclasses import dataclass, field

from pallet_suite.boxes import Box
from pallet_suite.envs.palletize import PalletEnv
from pallet_suite.pallet import PalletState
from pallet_suite.plan import PlanStep
from pallet_suite.placement.loop import play_episode
from pallet_suite.placement.teleport import TeleportTarget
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
    transport: dict | None = None  # the finished pile's transport verdict, when the scenario asks for one
    pile: list[PlanStep] = field(default_factory=list)  # the pallet it ended with, as a plan

    def as_dict(self) -> dict:
        return {"seed": self.seed, "reward": self.reward, "length": self.length, "utilization": self.utilization,
                "placed": self.placed, "end_reason": self.end_reason, "truncated": self.truncated,
                **({"transport": self.transport} if self.transport else {})}


def run_episode(env_or_scenario: PalletEnv | Scenario, planner: Planner, seed: int, mask: str = "heuristic",
                record: bool = False, **env_kwargs) -> EpisodeStats:
    """Play one episode through the placement loop on the teleport target.

    Given a Scenario, a PalletEnv is built with `mask` and `env_kwargs`; given an env, both are ignored.
    """
    env = env_or_scenario if isinstance(env_or_scenario, PalletEnv) else PalletEnv(
        scenario=env_or_scenario, mask=mask, **env_kwargs)
    target = TeleportTarget(env, record=record)
    episode = play_episode(target, planner, seed)
    ending = None
    last = episode.steps[-1] if episode.steps else None
    if last is not None and last.end in ("unstable", "infeasible") and last.row["box"] is not None:
        row = last.row
        ending = Ending(Box.from_dict(row["box"]), row["orientation"], tuple(row["used_cell"] or row["chosen_cell"]),
                        row["verdict"] or {"stable": False, "reason": last.end})
    end = None if episode.end_reason == "truncated" else episode.end_reason
    return EpisodeStats(seed, episode.reward, episode.length, episode.utilization, episode.placed, end,
                        episode.truncated, target.frames, ending, episode.transport, episode.pile)
