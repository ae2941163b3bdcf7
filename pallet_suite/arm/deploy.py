"""Deployment check in robosuite: a planner plans, the arm carries out every placement, and each
arm-mode verdict is compared with the teleport oracle's verdict for the same step of the same pile.

The teleport verdict is taken on the arm's own pile (its settled poses, in the oracle's frame), so
each comparison isolates one placement: carried and released by the arm versus teleported.
"""
from __future__ import annotations

import json
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from pallet_suite.errors import PalletError, PlacementError
from pallet_suite.planners.base import Planner, PlanningState
from pallet_suite.scenario import Scenario


def make_env(scenario: Scenario, robot: str, seed: int, video: bool = False):
    """A headless Palletize env for `scenario` (offscreen camera only when a video is wanted)."""
    import robosuite

    import pallet_suite.arm.environments.palletize  # noqa: F401  (registers the task)

    return robosuite.make("Palletize", robots=robot, scenario=scenario.to_dict(), seed=seed,
                          has_offscreen_renderer=video, use_camera_obs=False)


def env_info(scenario: Scenario, robot: str, seed: int) -> str:
    """The JSON robosuite's hdf5 layout stores to rebuild the env (`robosuite.make(env, **info)`)."""
    return json.dumps({"robots": robot, "scenario": scenario.to_dict(), "seed": seed})


class VideoRecorder:
    """Writes every `every`-th control step of the arena's `cellview` camera to an mp4 (OpenCV)."""

    def __init__(self, env, path: str, every: int = 4, size: tuple[int, int] = (320, 240)) -> None:
        import cv2

        self.env, self.every, self.size = env, every, size
        self.writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), 20.0 / every, size)
        if not self.writer.isOpened():
            raise PalletError(f"cannot write video to {path}")
        self.count = 0

    def __call__(self, action=None) -> None:
        if self.count % self.every == 0:
            import cv2

            frame = self.env.sim.render(camera_name="cellview", width=self.size[0], height=self.size[1])[::-1]
            self.writer.write(cv2.cvtColor(np.ascontiguousarray(frame), cv2.COLOR_RGB2BGR))
        self.count += 1

    def close(self) -> None:
        self.writer.release()


def _pose_error(achieved: np.ndarray, planned: np.ndarray, unit: float) -> dict:
    """x-y distance and z offset (scenario units), yaw (degrees, modulo a half turn) of achieved vs planned."""
    xy = float(np.linalg.norm(achieved[:2] - planned[:2]) / unit)
    dz = float((achieved[2] - planned[2]) / unit)
    w, z = achieved[3], achieved[6]
    yaw = float(np.degrees(2 * np.arctan2(z, w)))
    yaw = (yaw + 90.0) % 180.0 - 90.0
    return {"xy": xy, "z": dz, "yaw_deg": yaw}


def run_robosuite_deploy(scenario: Scenario, planner: Planner, episodes: int = 1, seed: int = 0,
                         robot: str = "UR5e", video: str | None = None, record: str | None = None,
                         progress: bool = True) -> dict:
    """Run `episodes` episodes with the arm doing every placement; per-placement report and summary."""
    from tqdm import tqdm

    from pallet_suite.arm.executor import ArmExecutor
    from pallet_suite.arm.verdict import judge_arm, reference_poses
    from pallet_suite.physics.oracle import StabilityOracle

    env = make_env(scenario, robot, seed, video=video is not None)
    stepper = env
    if record is not None:
        from robosuite.wrappers import DataCollectionWrapper

        raw_dir = tempfile.mkdtemp(prefix="pallet_demo_")
        stepper = DataCollectionWrapper(env, raw_dir)
    recorder = VideoRecorder(env, video) if video is not None else None
    executor = ArmExecutor(env, on_step=recorder, stepper=stepper.step)
    oracle = StabilityOracle(scenario)
    unit = scenario.metres_per_unit
    placements, episode_ends, seconds = [], [], []
    bar = tqdm(total=episodes * len(scenario.boxes), desc="arm placements", disable=not progress, leave=False)
    for episode in range(episodes):
        stepper.reset()
        planner.reset(seed + episode)
        end = "success"
        while env.remaining > 0:
            decision = planner.plan(PlanningState(env.pallet, env.buffer))
            box = env.buffer[decision.slot] if 0 <= decision.slot < len(env.buffer) else None
            if box is None:
                end = "empty slot"
                break
            try:
                placed = env.pallet.candidate(box, decision.orientation, *decision.cell)
            except PlacementError:
                end = "infeasible"
                break
            teleport = oracle.judge(env.pallet, placed)
            start = time.perf_counter()
            result = executor.execute(decision)
            seconds.append(time.perf_counter() - start)
            row = {"episode": episode, "index": len(env.pallet.placed), "box": box.to_dict(),
                   "cell": list(decision.cell), "orientation": decision.orientation,
                   "arm": result.as_dict(), "teleport": teleport.as_dict()}
            bar.update(1)
            if not result.ok:
                row.update(arm_verdict=None, agree=False, pose_error=None)
                placements.append(row)
                end = result.failure
                break
            verdict = judge_arm(env, placed, result.body, reference_poses(env, result.planned))
            achieved = env.oracle_pose(result.body, decision.orientation)
            row.update(arm_verdict=verdict.as_dict(), agree=verdict.stable == teleport.stable,
                       pose_error=_pose_error(achieved, result.planned, unit))
            placements.append(row)
            if not verdict.stable:
                end = "unstable"
                break
            env.commit_placement(placed, result.body)
        episode_ends.append({"episode": episode, "end_reason": end, "placed": len(env.pallet.placed),
                             "utilization": env.pallet.utilization})
    bar.close()
    demo_path = None
    if record is not None:
        from robosuite.scripts.collect_human_demonstrations import gather_demonstrations_as_hdf5

        stepper.close()
        Path(record).mkdir(parents=True, exist_ok=True)
        gather_demonstrations_as_hdf5(raw_dir, record, env_info(scenario, robot, seed))
        demo_path = str(Path(record) / "demo.hdf5")
    if recorder is not None:
        recorder.close()
    judged = [p for p in placements if p["arm_verdict"] is not None]
    errors = [p["pose_error"]["xy"] for p in judged]
    summary = {
        "robot": robot, "scenario": scenario.name, "episodes": episodes, "placements": len(placements),
        "arm_failures": sum(p["arm_verdict"] is None for p in placements),
        "agreement_rate": (sum(p["agree"] for p in judged) / len(judged)) if judged else None,
        "s_per_placement": statistics.median(seconds) if seconds else None,
        "pose_error_xy_median": statistics.median(errors) if errors else None,
        "pose_error_xy_max": max(errors) if errors else None,
        "success_rate": sum(e["end_reason"] == "success" for e in episode_ends) / episodes,
        "mean_utilization": float(np.mean([e["utilization"] for e in episode_ends])),
        "demo": demo_path, "video": video,
    }
    return {"summary": summary, "episodes": episode_ends, "placements": placements}
