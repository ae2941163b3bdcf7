"""The one placement loop: plan, check the slot, carry out, judge, record — on every target.

`play_episode` builds one pallet; `run_placements` builds several on the seeds `seed, seed + 1, ...`
and writes one summary whose keys are the same on every target (`SUMMARY_KEYS`), so teleport,
robosuite and the real cell sit in one table:

- `complete`: pallets that ended "success"; `success_rate`: that share; `mean_utilization`. With a
  scenario that names a transport test (`transport: {k: ...}`) a pallet with every box placed is a
  success only if it passes that test; otherwise it ends "transport_unsafe" (`TRANSPORT_UNSAFE`).
- `end_reasons`: how many episodes ended for each reason (`END_REASONS`).
- `placements`: placements carried out or attempted; `collisions`, `unreachable`: how many of
  them ended that way.
- `agreement_rate`: share of judged placements where the teleport verdict matches the arm's
  (None where the target judges only once).
- `s_per_placement`: median wall-clock seconds of carrying out one placement.
- `transport_k`: the acceleration (g) each finished pallet was tested at (EUMOS 40509,
  `pallet_suite.physics.transport`; the scenario's `transport: {k: ...}`), None without a test;
  `transport_safe`: share of pallets that pass it; `transport_safe_complete`: share that are complete
  and pass it; `transport_s_per_pallet`: median wall-clock seconds of one pallet's test (its cost).
"""
from __future__ import annotations

import statistics
from dataclasses import dataclass, field
from pallet_suite.errors import PlacementError, PlanError
from pallet_suite.pallet import PalletState
from pallet_suite.physics.transport import TRANSPORT_UNSAFE, pallet_verdict
from pallet_suite.placement.target import END_REASONS, Step, Target, TargetStop
from pallet_suite.plan import PlanStep
from pallet_suite.planners.base import Planner

SUMMARY_KEYS = ("target", "episodes", "complete", "success_rate", "mean_utilization", "end_reasons", "placements",
                "collisions", "unreachable", "agreement_rate", "s_per_placement", "transport_k", "transport_safe",
                "transport_safe_complete", "transport_s_per_pallet")


@dataclass
class Episode:
    """One pallet: how it ended, what it holds, and every placement's row."""

    episode: int
    seed: int
    end_reason: str
    stop_detail: str | None
    placed: int
    boxes_total: int
    utilization: float
    reward: float = 0.0
    length: int = 0
    truncated: bool = False
    steps: list[Step] = field(default_factory=list)
    extra: dict = field(default_factory=dict)
    transport: dict | None = None  # the finished pile's transport verdict (`transport.pallet_verdict`), if tested
    pile: list[PlanStep] = field(default_factory=list)  # the pallet it ended with, as a plan (`pile_plan`)

    def as_dict(self) -> dict:
        return {"episode": self.episode, "seed": self.seed, "end_reason": self.end_reason,
                "stop_detail": self.stop_detail, "placed": self.placed, "boxes_total": self.boxes_total,
                "utilization": self.utilization, **({"transport": self.transport} if self.transport else {}),
                "pile": [step.to_dict() for step in self.pile], **self.extra}


def play_episode(target: Target, planner: Planner, seed: int, episode: int = 0) -> Episode:
    """Build one pallet on `target` with `planner`, the boxes arriving in the order `seed` draws."""
    target.begin(seed)
    planner.reset(seed)
    end, detail, steps, reward = None, None, [], 0.0
    while end is None:
        try:
            state = target.state()
        except TargetStop as stop:
            end, detail = stop.end, stop.detail
            break
        if state is None:
            end = "success"
            break
        if target.truncated():
            end = "truncated"
            break
        try:
            placement = planner.plan(state)
        except PlanError as exc:  # a replayed plan whose next box is not on the buffer
            end, detail = "refused", str(exc)
            break
        if not target.projects:
            box = state.buffer[placement.slot] if 0 <= placement.slot < len(state.buffer) else None
            if box is None:
                end, detail = "empty_slot", f"slot {placement.slot} is empty"
                break
            try:
                state.pallet.candidate(box, placement.orientation, *placement.cell)
            except PlacementError as exc:
                end, detail = "infeasible", str(exc)
                break
        step = target.carry_out(placement)
        steps.append(step)
        reward += step.reward
        if step.end is not None:
            end, detail = step.end, step.detail
    extra = target.finish(end)
    end = extra.pop("end_reason", end)
    pallet = target.pallet
    k = pallet.scenario.transport_k
    transport = None if k is None else pallet_verdict(pallet, k)
    if end == "success" and transport is not None and not transport["passed"]:
        end, detail = TRANSPORT_UNSAFE, transport_detail(transport)
    elif end == TRANSPORT_UNSAFE and detail is None:  # the teleport env ended it so: say why
        detail = transport_detail(transport)
    return Episode(episode, seed, end, detail, len(pallet.placed), target.boxes_total(), pallet.utilization,
                   reward, len(steps), end == "truncated", steps, extra, transport, pile_plan(pallet))


def pile_plan(pallet: PalletState) -> list[PlanStep]:
    """The boxes on `pallet` in the order they were placed, as plan steps (box, cell, orientation): replayed by
    `pallet simulate` or tested by `pallet transport`, they rebuild the pile an episode ended with."""
    return [PlanStep(p.box, (p.cell[0], p.cell[1]), p.orientation) for p in pallet.placed]


def transport_detail(verdict: dict) -> str:
    """One line on why a finished pallet failed its transport test (`pallet_verdict`'s verdict)."""
    why = verdict["reason"] or f"{', '.join(verdict['failed'])} over its limit in {verdict['direction']}"
    return f"every box placed, but the pile fails the transport test at {verdict['k']:g} g: {why}"


def transport_summary(verdicts: list[dict | None], complete: list[bool]) -> dict:
    """The summary's transport keys (module doc) from each pallet's verdict (None: not tested) and whether
    it is complete; all None when no pallet was tested."""
    tested = [(v, done) for v, done in zip(verdicts, complete) if v is not None]
    if not tested:
        return {"transport_k": None, "transport_safe": None, "transport_safe_complete": None,
                "transport_s_per_pallet": None}
    return {"transport_k": tested[0][0]["k"],
            "transport_safe": sum(v["passed"] for v, _ in tested) / len(tested),
            "transport_safe_complete": sum(v["passed"] and done for v, done in tested) / len(tested),
            "transport_s_per_pallet": statistics.median(v["seconds"] for v, _ in tested)}


def summarize_episodes(target: str, episodes: list[Episode]) -> dict:
    """The summary every target reports (`SUMMARY_KEYS`)."""
    steps = [s for e in episodes for s in e.steps]
    judged = [s for s in steps if s.teleport_stable is not None and s.arm_stable is not None]
    seconds = [s.seconds for s in steps if s.seconds is not None]
    reasons = {reason: sum(e.end_reason == reason for e in episodes) for reason in END_REASONS}
    n = len(episodes)
    return {
        "target": target, "episodes": n, "complete": reasons["success"],
        "success_rate": reasons["success"] / n if n else None,
        "mean_utilization": statistics.fmean(e.utilization for e in episodes) if n else None,
        "end_reasons": {k: v for k, v in reasons.items() if v},
        "placements": len(steps), "collisions": sum(s.end == "collision" for s in steps),
        "unreachable": sum(s.end == "unreachable" for s in steps),
        "agreement_rate": sum(s.teleport_stable == s.arm_stable for s in judged) / len(judged) if judged else None,
        "s_per_placement": statistics.median(seconds) if seconds else None,
        **transport_summary([e.transport for e in episodes], [e.end_reason == "success" for e in episodes]),
    }


def run_placements(target: Target, planner: Planner, episodes: int, seed: int = 0) -> tuple[dict, list[Episode]]:
    """(summary, episodes) of `episodes` pallets on the seeds `seed, seed + 1, ...` (fewer when the operator
    halts the run); the target is closed after the last one and its own summary fields join the common ones."""
    played = []
    try:
        for episode in range(episodes):
            played.append(play_episode(target, planner, seed + episode, episode))
            if target.halted():
                break
    finally:
        extra = target.close()
    return {**summarize_episodes(target.name, played), **extra}, played

