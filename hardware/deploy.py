"""The real cell, end to end: read tags, plan, move the arm over CAN, check where the tool went, report per box.

`run_hardware_deploy` is what `pallet deploy --target hardware` calls. With `dry_run` the arm is the
in-process simulated arm on python-can's virtual bus and the tool pose is read back from its MuJoCo
model; on real drives it is the forward kinematics of the drives' reported positions.
"""
from __future__ import annotations

import logging
import math
import statistics
import time
from pathlib import Path

import numpy as np
from tqdm import tqdm

from hardware.camera.base import FrameSource, Intrinsics
from hardware.cell import open_cell
from hardware.errors import CameraError, HardwareError, MotionError, SafetyStop, TagError
from hardware.motion.calibration import Calibration, load_calibration
from hardware.motion.plan import MotionPlanner
from hardware.sim.faults import FaultPlan
from hardware.tags.buffer import read_buffer
from hardware.tags.detect import TagDetector
from hardware.tags.registry import TagRegistry, load_registry
from pallet_suite.boxes import BoxSequence
from pallet_suite.errors import PlacementError
from pallet_suite.pallet import PalletState, PlacedBox
from pallet_suite.planners.base import Planner, PlanningState
from pallet_suite.scenario import Scenario

log = logging.getLogger("hardware.deploy")


def camera_intrinsics(calibration: Calibration) -> Intrinsics:
    """The calibrated camera's intrinsics as a frame source reports them."""
    cam = calibration.camera
    return Intrinsics(cam.width, cam.height, cam.matrix[0, 0], cam.matrix[1, 1], cam.matrix[0, 2], cam.matrix[1, 2],
                      tuple(float(k) for k in cam.distortion))


def open_camera(camera: str, calibration: Calibration, registry: TagRegistry, seed: int) -> FrameSource:
    """`synthetic`, `realsense`, a RealSense recording (.bag/.db3), or anything OpenCV's VideoCapture opens."""
    if camera == "synthetic":
        from hardware.camera.synthetic import SyntheticCamera

        return SyntheticCamera(camera_intrinsics(calibration), registry.tag_size, seed=seed)
    if camera == "realsense" or Path(camera).suffix.lower() in (".bag", ".db3"):
        from hardware.camera.realsense import RealSenseSource

        return RealSenseSource(None if camera == "realsense" else camera)
    from hardware.camera.opencv import VideoCaptureSource

    return VideoCaptureSource(camera, camera_intrinsics(calibration))


def _signed_yaw(angle: float) -> float:
    return (angle + math.pi) % (2 * math.pi) - math.pi


def _yaw_error(a: float, b: float) -> float:
    return abs(_signed_yaw(a - b))


def _next_buffer(source: FrameSource, detector: TagDetector, registry: TagRegistry, calibration: Calibration,
                 metres_per_unit: float, wait: bool) -> tuple | None:
    """The buffer from the next frame with a tag; with `wait`, frames without tags are skipped.

    None when the source has ended (or, without `wait`, when the frame shows no box).
    """
    while True:
        try:
            frame = source.read()
        except CameraError:
            return None
        seen = read_buffer(detector.detect(frame), registry, calibration, metres_per_unit)
        if any(s is not None for s in seen):
            return seen
        if not wait:
            return None


def released_pose(calibration: Calibration, placed: PlacedBox, tool_position: np.ndarray, yaw_offset: float) -> np.ndarray:
    """The pallet-state pose row of a box let go with the tool at `tool_position` (base frame, box top centre).

    Bottom-centre position in the pallet frame (m), the yaw left over from the release as a
    quaternion, no crush: what the cell knows about a box it has just put down.
    """
    local = calibration.pallet.to_local(tool_position)
    local[2] -= placed.extent[2] * calibration.metres_per_cell
    return np.array([*local, math.cos(yaw_offset / 2), 0.0, 0.0, math.sin(yaw_offset / 2), 0.0])


def run_hardware_deploy(scenario: Scenario, planner: Planner, camera: str, can_interface: str, can_channel: str,
                        dry_run: bool, can_log: str | None, seed: int, progress: bool,
                        calibration: Calibration | None = None, registry: TagRegistry | None = None,
                        fault: FaultPlan | None = None, picture: str | None = None) -> dict:
    """Run one pallet on the cell; `{"summary": {...}, "placements": [one dict per box]}`.

    A safety stop ends the run at once (every drive quick-stopped, nothing more sent); the summary
    names the joint and the reason. A tag or pose that cannot be trusted or reached ends the run
    with status "refused" and the message, the arm at rest. `fault` injects a fault into the simulated arm (dry runs only);
    `picture` writes a PNG of the run (pallet from above, tool error per box).
    """
    calibration = calibration or load_calibration()
    registry = registry or load_registry()
    registry.check_scenario(scenario)
    if scenario.buffer_size != len(calibration.buffer_slots):
        raise HardwareError(f"scenario buffer size {scenario.buffer_size} but the calibration has "
                            f"{len(calibration.buffer_slots)} buffer slots")
    if camera == "synthetic" and not dry_run:
        raise HardwareError("--camera synthetic shows simulated boxes: use it with --dry-run only")
    if fault is not None and not dry_run:
        raise HardwareError("faults can only be injected into the simulated arm (dry run)")
    motion = MotionPlanner(calibration)
    detector = TagDetector(registry.tag_size)
    source = open_camera(camera, calibration, registry, seed)
    rng = np.random.default_rng(seed)
    conveyor = arrivals = None
    if camera == "synthetic":
        from hardware.sim.conveyor import SimulatedConveyor

        conveyor = SimulatedConveyor(calibration, source, scenario.metres_per_unit, rng)
        tagged = sorted(registry.boxes.items())
        arrivals = BoxSequence(list(range(len(tagged))), scenario.buffer_size, rng)
    mpu = scenario.metres_per_unit
    pallet = PalletState(scenario)
    planner.reset(seed)
    placements: list[dict] = []
    status, stop, refusal = "completed", None, None
    latencies: list[float] = []
    placed_tags: set[int] = set()
    started = time.monotonic()
    total = len(scenario.boxes)
    bar = tqdm(total=total, desc="deploy", unit="box", disable=not progress)
    cell = open_cell(calibration, motion.arm, can_interface, can_channel, dry_run, can_log)
    try:
        q = cell.driver.move(motion.home)
        for index in range(total):
            if conveyor is not None:
                conveyor.present([None if i is None else tagged[i] for i in arrivals.buffer])
            seen = _next_buffer(source, detector, registry, calibration, mpu, wait=conveyor is None)
            if seen is None:
                status = "camera_ended" if conveyor is None else "no_boxes_seen"
                break
            for s in seen:
                if s is not None and s.tag_id in placed_tags:
                    raise TagError(f"tag {s.tag_id} was already placed on the pallet: refusing a duplicate reading")
            t0 = time.perf_counter()
            decision = planner.plan(PlanningState(pallet, tuple(s.box if s else None for s in seen)))
            if not 0 <= decision.slot < len(seen) or seen[decision.slot] is None:
                status = "empty_slot"
                break
            chosen = seen[decision.slot]
            try:
                placed = pallet.candidate(chosen.box, decision.orientation, *decision.cell)
            except PlacementError as exc:
                status = "infeasible"
                log.warning("box %d: %s", index, exc)
                break
            stack_top = float(pallet.heightmap.max()) * calibration.metres_per_cell
            waypoints = motion.pick_and_place(chosen.pick, placed, stack_top, q)
            latencies.append((time.perf_counter() - t0) * 1000.0)
            record = {"index": index, "tag": chosen.tag_id, "box": chosen.box.to_dict(), "slot": decision.slot,
                      "orientation": decision.orientation, "cell": [*placed.cell]}
            placements.append(record)
            for waypoint in waypoints:
                if fault is not None and fault.due(index, waypoint.name):
                    fault.apply(cell.sim)
                q = cell.driver.move(waypoint.q)
                if waypoint.name in ("pick", "place"):
                    cell.gripper.set(waypoint.suction)
                if waypoint.name == "place":
                    if cell.sim is not None:
                        position, rotation = cell.sim.tool_pose()
                    else:
                        position, rotation = motion.arm.tool_pose(q)
                    yaw = math.atan2(rotation[1, 0], rotation[0, 0])
                    error = float(np.linalg.norm(position - waypoint.pose.position))
                    yaw_error = _yaw_error(yaw, waypoint.pose.yaw)
                    record.update(planned=np.round(waypoint.pose.position, 5).tolist(),
                                  achieved=np.round(position, 5).tolist(), position_error_mm=error * 1000.0,
                                  yaw_error_deg=math.degrees(yaw_error),
                                  within_tolerance=bool(error <= calibration.tolerance_position
                                                        and yaw_error <= calibration.tolerance_yaw))
                    pose = released_pose(calibration, placed, position, _signed_yaw(yaw - waypoint.pose.yaw))
            pallet.add(placed, pose)
            placed_tags.add(chosen.tag_id)
            record["placed"] = True
            if arrivals is not None:
                arrivals.take(decision.slot)
            log.info("box %d tag %d -> cell %s orientation %d: tool error %.2f mm %.2f deg", index, chosen.tag_id,
                     record["cell"], decision.orientation, record["position_error_mm"], record["yaw_error_deg"])
            bar.update(1)
        q = cell.driver.move(motion.home)
    except SafetyStop as exc:
        status, stop = "safe_stop", exc
        log.error("%s", exc)
    except (TagError, MotionError) as exc:
        status, refusal = "refused", str(exc)
        log.error("refused: %s", exc)
    finally:
        bar.close()
        cell.close()
        source.close()
    done = [p for p in placements if p.get("placed")]
    summary = {
        "status": status, "boxes_placed": len(done), "boxes_total": total, "utilization": pallet.utilization,
        "max_position_error_mm": max((p["position_error_mm"] for p in done), default=None),
        "max_yaw_error_deg": max((p["yaw_error_deg"] for p in done), default=None),
        "tolerance_mm": calibration.tolerance_position * 1000.0,
        "tolerance_deg": math.degrees(calibration.tolerance_yaw),
        "all_within_tolerance": all(p["within_tolerance"] for p in done) and bool(done),
        "plan_latency_ms_median": statistics.median(latencies) if latencies else None,
        "stop_joint": stop.joint if stop else None, "stop_reason": stop.reason if stop else refusal,
        "dry_run": dry_run, "can": f"{'virtual' if dry_run else can_interface}:{can_channel}",
        "can_log": can_log, "duration_s": time.monotonic() - started,
    }
    report = {"summary": summary, "placements": placements}
    if picture is not None:
        from hardware.report import save_run_picture

        summary["picture"] = str(save_run_picture(report, scenario, picture))
    return report
