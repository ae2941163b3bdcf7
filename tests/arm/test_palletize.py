"""The robosuite Palletize task against the simulated arm: make, scripted plans, collapse, demos."""
from __future__ import annotations

import json

import pytest
from click.testing import CliRunner

import pallet_suite  # noqa: F401  (registers the task lazily)
from pallet_suite.planners.base import Placement, Planner, PlanningState
from pallet_suite.scenario import load_scenario, parse_scenario

robosuite = pytest.importorskip("robosuite")

HARD = {"size": [12, 12, 6], "density": 1200, "rigidity": 3}
SOFT = {"size": [12, 12, 6], "density": 150, "rigidity": 0.5}
# 28 kg: its weight (277 N) is over the soft box's crush capacity (1e4 Pa x 0.5^2 x top area = 232 N).
HEAVY = {"size": [12, 12, 8], "density": 1500, "rigidity": 3}
POSE_TOL_IN = 0.25         # planned vs achieved x-y position of every placed box
REPLAY_STATE_TOL = 1e-6    # replayed vs recorded mujoco state (qpos, qvel), max abs difference


def small_scenario(boxes: list[dict], buffer_size: int):
    data = load_scenario(preset="real").to_dict()
    data.update(name="arm-test", buffer_size=buffer_size, boxes=[{**b, "count": 1} for b in boxes])
    return parse_scenario(data)


class ScriptedPlanner(Planner):
    """Places boxes in a fixed order: (box dict, cell) pairs, picking the slot holding that box."""

    def __init__(self, steps: list[tuple[dict, tuple[int, int]]]) -> None:
        self.steps, self.k = steps, 0

    def reset(self, seed=None) -> None:
        self.k = 0

    def plan(self, state: PlanningState) -> Placement:
        box, cell = self.steps[self.k]
        self.k += 1
        slot = next(i for i, b in enumerate(state.buffer) if b is not None and b.to_dict() == {
            k: float(v) if k != "size" else [float(s) for s in v] for k, v in box.items()})
        return Placement(slot, 0, cell)


@pytest.mark.parametrize("robot", ["UR5e", "Panda"])
def test_make_after_import(robot):
    env = robosuite.make("Palletize", robots=robot)
    obs = env.reset()
    assert env.action_dim == 7  # OSC pose (6) + vacuum
    assert obs["object-state"].shape == (len(env.boxes), 7)
    assert obs["pallet-state"].shape == (2, 24, 24, 20)
    assert obs["buffer-state"].shape == (1, 5)
    assert env.buffer[0] is not None and env.held is None
    env.close()


@pytest.fixture(scope="module")
def three_box_run(tmp_path_factory):
    """A scripted 3-box plan (two on the floor, one stacked hard-on-hard), recorded as a demo."""
    from pallet_suite.arm.deploy import run_robosuite_deploy

    scenario = small_scenario([HARD, {**HARD, "density": 1000}, {**HARD, "density": 800}], buffer_size=1)

    class InOrder(Planner):
        def plan(self, state):
            cells = [(0, 0), (12, 0), (0, 0)]
            return Placement(0, 0, cells[len(state.pallet.placed)])

    out = tmp_path_factory.mktemp("demo")
    report = run_robosuite_deploy(scenario, InOrder(), episodes=1, seed=3, record=str(out), progress=False)
    return report, out / "demo.hdf5"


def test_scripted_plan_reaches_targets_and_is_stable(three_box_run):
    report, _ = three_box_run
    rows = report["placements"]
    assert [r["arm"]["ok"] for r in rows] == [True, True, True]
    assert all(r["arm_verdict"]["stable"] and r["teleport"]["stable"] for r in rows)
    assert all(r["pose_error"]["xy"] < POSE_TOL_IN for r in rows)
    assert rows[2]["cell"] == [0, 0]  # the third box is on top of the first
    assert report["summary"]["agreement_rate"] == 1.0
    assert report["episodes"][0]["end_reason"] == "success"


def test_arm_reproduces_hard_on_soft_collapse():
    from pallet_suite.arm.deploy import run_robosuite_deploy

    scenario = small_scenario([SOFT, HEAVY], buffer_size=1)   # the cell's one buffer slot: soft first
    planner = ScriptedPlanner([(SOFT, (0, 0)), (HEAVY, (0, 0))])
    report = run_robosuite_deploy(scenario, planner, episodes=1, seed=0, progress=False, arrival_order=[0, 1])
    first, second = report["placements"]
    assert first["arm_verdict"]["stable"] and first["teleport"]["stable"]
    assert second["arm"]["ok"]
    assert not second["arm_verdict"]["stable"] and second["arm_verdict"]["reason"] == "sink"
    assert not second["teleport"]["stable"]
    assert second["arm_verdict"]["sink"] > 2 * scenario.thresholds.sink
    assert report["episodes"][0]["end_reason"] == "unstable"


@pytest.mark.parametrize("mode", ["states", "actions"])
def test_recorded_demo_replays(three_box_run, mode):
    from pallet_suite.cli import main

    _, demo = three_box_run
    assert demo.is_file()
    result = CliRunner().invoke(main, ["replay", str(demo), "--mode", mode, "--json"])
    assert result.exit_code == 0, result.output
    report = json.loads(result.output[result.output.index("{"):])
    assert len(report["demos"]) == 1 and report["demos"][0]["steps"] > 200  # three placements, ~100 steps each
    assert report["max_state_error"] <= REPLAY_STATE_TOL


def test_replay_bad_file_is_one_line_error(tmp_path):
    from pallet_suite.cli import main

    bad = tmp_path / "x.hdf5"
    bad.write_text("not hdf5")
    result = CliRunner().invoke(main, ["replay", str(bad)])
    assert result.exit_code == 2
    assert "not an hdf5 file" in result.output


def test_replay_video_has_the_asked_size_camera_and_rate(three_box_run, tmp_path):
    import cv2

    from pallet_suite.cli import main

    _, demo = three_box_run
    video = tmp_path / "replay.mp4"
    args = ["replay", str(demo), "--mode", "states", "--video", str(video), "--camera", "frontview",
            "--video-size", "160", "96", "--fps", "1", "--json"]
    result = CliRunner().invoke(main, args)
    assert result.exit_code == 0, result.output
    capture = cv2.VideoCapture(str(video))
    ok, frame = capture.read()
    assert ok and frame.shape == (96, 160, 3)
    assert capture.get(cv2.CAP_PROP_FPS) == pytest.approx(1.0)
    steps = json.loads(result.output[result.output.index("{"):])["demos"][0]["steps"]
    assert capture.get(cv2.CAP_PROP_FRAME_COUNT) == pytest.approx((steps + 1) / 20, abs=2)  # a frame per 20 steps
    assert "--video: rendering 160x96 at 1 fps costs about 5x" in result.stderr  # the slow option says so
