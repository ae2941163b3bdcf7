"""Deployment check in robosuite: the env, its recorder and video, and the run of the placement loop
(`pallet_suite.placement.loop`) on the robosuite target (`pallet_suite.arm.target`), whose summary
has the keys every target reports plus the arm's own (pose error, arm failures, demo, video).
"""
from __future__ import annotations

import json
import shutil
import statistics
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pallet_suite.arm.quiet import import_robosuite, quiet_robosuite
from pallet_suite.errors import PalletError
from pallet_suite.placement.loop import run_placements
from pallet_suite.planners.base import Planner
from pallet_suite.planners.plan_replay import PlanPlanner, plan_outcome
from pallet_suite.scenario import Scenario


def controller_config(controller: str | dict | None, robot: str) -> dict | None:
    """A robosuite composite controller config from a name ("BASIC": the OSC executor's), a JSON file path
    or a dict; None or "JOINT": absolute joint position control, which the joint executor (the default)
    drives. Loaded here so a demo file stores the config itself."""
    if controller is None or controller == "JOINT":
        from pallet_suite.arm.joint_executor import joint_controller_config

        return joint_controller_config(robot)
    if isinstance(controller, dict):
        return controller
    from robosuite.controllers import load_composite_controller_config

    try:
        return load_composite_controller_config(controller=controller, robot=robot)
    except Exception as exc:  # robosuite raises bare Exceptions / FileNotFoundError for unknown names
        raise PalletError(f"cannot load controller {controller!r} for {robot}: {exc}") from None


def make_env(scenario: Scenario, robot: str, seed: int, video: bool = False, controller: str | dict | None = None,
             verbose: bool = False, **task_kwargs):
    """A headless Palletize env for `scenario` (offscreen camera only when a video is wanted).

    controller: see `controller_config`; task_kwargs go to the task (reward_shaping, ...).
    """
    robosuite = import_robosuite(verbose)
    return robosuite.make("Palletize", robots=robot, scenario=scenario.to_dict(), seed=seed,
                          controller_configs=controller_config(controller, robot),
                          has_offscreen_renderer=video, use_camera_obs=False, **task_kwargs)


def env_info(scenario: Scenario, robot: str, seed: int, controller: dict | None = None,
             arrival_order: list[int] | None = None) -> str:
    """The JSON robosuite's hdf5 layout stores to rebuild the env (`robosuite.make(env, **info)`)."""
    info = {"robots": robot, "scenario": scenario.to_dict(), "seed": seed}
    if controller is not None:
        info["controller_configs"] = controller
    if arrival_order is not None:
        info["arrival_order"] = arrival_order
    return json.dumps(info)


@dataclass(frozen=True)
class VideoSettings:
    """What a video shows and how big: a camera of the model ("cellview" sees robot, pallet and
    buffer; robosuite's "frontview", "birdview", ... also exist), frame size and frame rate.

    Frames are taken every `control_freq / fps` control steps, so playback runs in real time.
    """

    camera: str = "cellview"
    width: int = 640
    height: int = 480
    fps: float = 10.0

    def __post_init__(self) -> None:
        if not (16 <= self.width <= 1280 and 16 <= self.height <= 960):
            raise PalletError(f"video size must be within 16x16 and 1280x960, got {self.width}x{self.height}")
        if self.fps <= 0:
            raise PalletError(f"video fps must be positive, got {self.fps}")

    def cost_note(self) -> str:
        """What the video will cost, said when one is asked for (rendering dominates a robosuite run)."""
        return (f"--video: rendering {self.width}x{self.height} at {self.fps:g} fps costs about 5x the CPU of the run "
                "without it (the three-box plan: about 8 s of CPU without, 32-38 s with, measured on 2 cores)")


class VideoRecorder:
    """Writes frames of one camera to an mp4 (OpenCV), one every `control_freq / fps` control steps."""

    def __init__(self, env, path: str, settings: VideoSettings = VideoSettings()) -> None:
        import cv2

        if settings.camera not in env.sim.model.camera_names:
            raise PalletError(f"no camera {settings.camera!r} (cameras: {', '.join(env.sim.model.camera_names)})")
        self.env, self.settings = env, settings
        self.every = max(1, round(env.control_freq / settings.fps))
        self.size = (settings.width, settings.height)
        self.writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), env.control_freq / self.every,
                                      self.size)
        if not self.writer.isOpened():
            raise PalletError(f"cannot write video to {path}")
        self.count = 0

    def __call__(self, action=None) -> None:
        if self.count % self.every == 0:
            import cv2

            frame = self.env.sim.render(camera_name=self.settings.camera, width=self.size[0],
                                        height=self.size[1])[::-1]
            self.writer.write(cv2.cvtColor(np.ascontiguousarray(frame), cv2.COLOR_RGB2BGR))
        self.count += 1

    def close(self) -> None:
        self.writer.release()


class StepProgress:
    """Shows the executor's phase and control steps on a tqdm bar, and forwards each step to `then`."""

    def __init__(self, bar, executor=None, then=None, every: int = 10) -> None:
        self.bar, self.executor, self.then, self.every = bar, executor, then, every
        self.count = 0

    def __call__(self, action=None) -> None:
        if self.then is not None:
            self.then(action)
        self.count += 1
        if self.count % self.every == 0 and not self.bar.disable:
            phase = getattr(self.executor, "phase", None)
            self.bar.set_postfix_str(f"{phase + ', ' if phase else ''}step {self.count}", refresh=False)


def _gather_demo(raw_dir: str, record: Path, info: str) -> tuple[str | None, str | None]:
    """(path of demo.hdf5, None), or (None, why) when robosuite kept no episode; the raw recording is removed.

    robosuite's gatherer keeps only successful episodes (every box on the pallet); a file without
    demos would replay nothing, so it is not left behind.
    """
    import h5py
    from robosuite.scripts.collect_human_demonstrations import gather_demonstrations_as_hdf5

    try:
        record.mkdir(parents=True, exist_ok=True)
        gather_demonstrations_as_hdf5(raw_dir, str(record), info)
    finally:
        shutil.rmtree(raw_dir, ignore_errors=True)
    path = record / "demo.hdf5"
    with h5py.File(path, "r") as f:
        demos = len(f["data"].keys()) if "data" in f else 0
    if demos:
        return str(path), None
    path.unlink()
    return None, ("robosuite saved no demo: it keeps only episodes that end with every box on the pallet, "
                  "and none did")


def torque_summary(placements: list[dict]) -> dict:
    """How hard the arm's motors had to work: the placements whose holding torque passed a motor's limit
    (`Palletize.take_torque_peak`: robosuite applies a held box's dynamics beside the motors, so the simulated
    arm carries what a real one could not), and the largest (share of its limit) with its joint."""
    arms = [p["arm"] for p in placements]
    worst = max(arms, key=lambda a: a["peak_torque_ratio"], default=None)
    return {"torque_over_limit": sum(a["peak_torque_ratio"] > 1.0 for a in arms),
            "peak_torque_ratio": None if worst is None else worst["peak_torque_ratio"],
            "peak_torque_joint": None if worst is None else worst["peak_torque_joint"]}


def torque_warning(summary: dict) -> str | None:
    """The line that says a run asked more of the arm's motors than they give, None when it did not."""
    over = summary.get("torque_over_limit")
    if not over:
        return None
    return (f"warning: {over} of {summary['placements']} placements needed more torque than the "
            f"{summary['robot']}'s motors give just to hold the arm and its box (up to "
            f"{summary['peak_torque_ratio']:.2f}x the limit, {summary['peak_torque_joint']}): robosuite carried "
            "them, a real arm would stop or sag; see each placement's arm.peak_torque_ratio")


def run_robosuite_deploy(scenario: Scenario, planner: Planner, episodes: int = 1, seed: int = 0,
                         robot: str = "UR5e", video: str | None = None, record: str | None = None,
                         progress: bool = True, controller: str | dict | None = None,
                         video_settings: VideoSettings = VideoSettings(), verbose: bool = False,
                         arrival_order: list[int] | None = None) -> dict:
    """Run `episodes` pallets on the seeds `seed, seed + 1, ...` with the arm doing every placement:
    `{"summary", "episodes", "placements"}` (the placement loop's keys, see `pallet_suite.placement.loop`).

    controller: robosuite controller name, JSON file or config (the executor needs OSC_POSE delta
    arm control); video_settings: camera, size and fps of `video`; verbose: robosuite's own logs;
    arrival_order: the order the scenario's boxes arrive in (default: the order the teleport env draws
    for each episode's seed, so a seed means the same boxes on every target). With a
    PlanPlanner the summary says how many of the plan's placements the worst episode executed and,
    if not all, which one stopped it and why.
    """
    quiet_robosuite(verbose)
    from tqdm import tqdm

    from pallet_suite.arm.executor import executor_for
    from pallet_suite.arm.target import RobosuiteTarget

    controller = controller_config(controller, robot)
    env = make_env(scenario, robot, seed, video=video is not None, controller=controller, verbose=verbose,
                   arrival_order=arrival_order)
    stepper = env
    if record is not None:
        from robosuite.wrappers import DataCollectionWrapper

        raw_dir = tempfile.mkdtemp(prefix="pallet_demo_")
        stepper = DataCollectionWrapper(env, raw_dir)
    recorder = VideoRecorder(env, video, video_settings) if video is not None else None
    bar = tqdm(total=episodes * len(scenario.boxes), desc="arm placements", disable=not progress, leave=False)
    steps = StepProgress(bar, then=recorder)
    executor = executor_for(env, on_step=steps, stepper=stepper.step)
    steps.executor = executor
    target = RobosuiteTarget(env, executor, stepper.reset, arrival_order, on_placed=lambda: bar.update(1))
    try:
        summary, played = run_placements(target, planner, episodes, seed)
    finally:
        bar.close()
    demo_path = demo_error = None
    if record is not None:
        stepper.close()
        demo_path, demo_error = _gather_demo(raw_dir, Path(record),
                                             env_info(scenario, robot, seed, controller, arrival_order))
    if recorder is not None:
        recorder.close()
    placements = [step.row for episode in played for step in episode.steps]
    errors = [p["pose_error"]["xy"] for p in placements if p["pose_error"] is not None]
    summary.update({
        "robot": robot, "scenario": scenario.name,
        "arm_failures": sum(p["arm_verdict"] is None for p in placements),
        **torque_summary(placements),
        "pose_error_xy_median": statistics.median(errors) if errors else None,
        "pose_error_xy_max": max(errors) if errors else None,
        "demo": demo_path, "demo_error": demo_error, "video": video,
        "video_settings": None if video is None else {**video_settings.__dict__, "every_steps": recorder.every},
    })
    if isinstance(planner, PlanPlanner):
        worst = min(played, key=lambda e: e.placed)
        summary.update(plan_outcome(len(planner.steps), worst.placed, f"episode {worst.episode}: "
                                    f"{worst.stop_detail or worst.end_reason}"))
    return {"summary": summary, "episodes": [e.as_dict() for e in played], "placements": placements}
