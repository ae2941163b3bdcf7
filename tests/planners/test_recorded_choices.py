"""On the `paper` and `real` catalogues the planners read boxes exactly as before issue 22 made box properties
inputs: the per-cell encodings, greedy's ranked scores and the choices of greedy and of the bundled learned
planners match, bit for bit, a record made by the code before that change (`data/recorded_choices.json`).

The record was generated from commit d6f0084 (before the change) with

    .venv/bin/python -m tests.planners.test_recorded_choices

Regenerate it the same way only for a change that is meant to alter what the planners choose on these
catalogues, and say so in the commit.
"""
from __future__ import annotations

import hashlib
import json
import sys
from pathlib import Path

import pytest

from pallet_suite.cells import OptionEncoder
from pallet_suite.labelling.states import mid_episode_queries
from pallet_suite.planners.base import Placement, Planner, PlanningState
from pallet_suite.planners.greedy import GreedyPlanner
from pallet_suite.planners.options import enumerate_options
from pallet_suite.planners.rollout import run_episode
from pallet_suite.resources import asset
from pallet_suite.scenario import load_scenario

RECORD = Path(__file__).parent / "data" / "recorded_choices.json"
STATES = 3          # mid-episode states per catalogue whose encodings and greedy ranks are recorded
EPISODES = {        # (planner, scenario) -> seeds whose every choice is recorded
    ("greedy", "paper"): [0],
    ("greedy", "real"): [0, 1],
    ("checkpoint:paper", "paper"): [0],
    ("checkpoint:real", "real"): [0, 1],
}
PAPER_MASK_STEPS = 15  # the paper planner's learned env mask costs ~0.4 s a step on one core: its first 15


class Recording(Planner):
    """Plays another planner's choices and keeps them as [slot, orientation, x, y]."""

    def __init__(self, inner: Planner) -> None:
        self.inner, self.choices = inner, []
        self.name = inner.name

    def reset(self, seed: int | None = None) -> None:
        self.inner.reset(seed)

    def plan(self, state: PlanningState) -> Placement:
        placement = self.inner.plan(state)
        self.choices.append([placement.slot, placement.orientation, *placement.cell])
        return placement


def state_records(name: str) -> list[dict]:
    """Per mid-episode state: a digest of every option's encoding and greedy's ranked (score, choice) list."""
    scenario = load_scenario(name)
    encoder, greedy = OptionEncoder(scenario), GreedyPlanner(scenario)
    out = []
    for query in mid_episode_queries(scenario, STATES, seed=7):
        digest = hashlib.sha256()
        for box in scenario.box_types:
            for orientation in scenario.orientations:
                channels, fits = encoder.encode(query.state, box, orientation)
                digest.update(channels.tobytes())
                digest.update(fits.tobytes())
        buffer = tuple(scenario.box_types[:scenario.buffer_size])
        state = PlanningState(query.state, buffer)
        ranked = greedy.rank(state, enumerate_options(state, greedy.mask))
        out.append({"encodings": digest.hexdigest(),
                    "greedy": [[score, option.slot, option.orientation, x, y] for score, option, x, y in ranked]})
    return out


def episode_record(planner_name: str, scenario_name: str, seed: int) -> dict:
    """Every choice of one episode (the learned planners with their own learned mask, as `pallet eval` runs them)."""
    scenario = load_scenario(scenario_name)
    if planner_name.startswith("checkpoint:"):
        from pallet_suite.train.planner import PolicyPlanner

        folder = asset("checkpoints", planner_name.split(":")[1])
        planner = PolicyPlanner.load(folder, scenario, seed=seed)
        kwargs = {"mask": "learned", "mask_checkpoint": folder,
                  "max_steps": PAPER_MASK_STEPS if scenario_name == "paper" else None}
    else:
        planner, kwargs = GreedyPlanner(scenario, seed=seed), {}
    recording = Recording(planner)
    stats = run_episode(scenario, recording, seed, **kwargs)
    return {"choices": recording.choices, "utilization": stats.utilization, "end_reason": stats.end_reason}


def current_record() -> dict:
    """What this code computes for the record (see the module docstring)."""
    return {"states": {name: state_records(name) for name in ("paper", "real")},
            "episodes": {f"{planner}@{scenario}#{seed}": episode_record(planner, scenario, seed)
                         for (planner, scenario), seeds in EPISODES.items() for seed in seeds}}


@pytest.fixture(scope="module")
def recorded() -> dict:
    return json.loads(RECORD.read_text())


@pytest.mark.parametrize("name", ["paper", "real"])
def test_encodings_and_greedy_scores_are_bit_identical(recorded, name):
    assert json.loads(json.dumps(state_records(name))) == recorded["states"][name]


@pytest.mark.parametrize("key", [f"{p}@{s}#{seed}" for (p, s), seeds in EPISODES.items() for seed in seeds])
def test_planners_choose_as_before(recorded, key):
    planner, rest = key.split("@")
    scenario, seed = rest.split("#")
    assert json.loads(json.dumps(episode_record(planner, scenario, int(seed)))) == recorded["episodes"][key]


if __name__ == "__main__":
    RECORD.parent.mkdir(exist_ok=True)
    RECORD.write_text(json.dumps(current_record(), indent=1) + "\n")
    print(f"wrote {RECORD}", file=sys.stderr)
