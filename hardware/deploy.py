"""The real cell, end to end: every input checked before anything moves, then the placement loop on the
cell target (`pallet_suite.hardware.target`), and one report per run.

`run_hardware_deploy` is what `pallet deploy --target hardware` calls.
"""
from __future__ import annotations

from pathlib import Path
from typing import Sequence

from pallet_suite.hardware.can.bus import check_log_path, resolve_bus
from pallet_suite.hardware.cell import check_object_dictionaries
from pallet_suite.hardware.errors import CameraError, HardwareError
from pallet_suite.hardware.motion.calibration import Calibration, load_calibration
from pallet_suite.hardware.sim.faults import CAMERA_KINDS, FaultPlan
from pallet_suite.hardware.tags.registry import TagRegistry, load_registry
from pallet_suite.hardware.target import (CellTarget, camera_intrinsics, open_camera,  # noqa: F401  (their home
                                          released_pose, tags_in_order)                 # before the cell target)
from pallet_suite.placement.loop import run_placements
from pallet_suite.plan import PlanStep
from pallet_suite.planners.base import Planner
from pallet_suite.planners.plan_replay import PlanPlanner, plan_outcome
from pallet_suite.scenario import Scenario



def plan_tags(registry: TagRegistry, steps: Sequence[PlanStep]) -> list[int]:
    """A tag id per plan step, the lowest free one whose box is the step's; TagError when the registry
    has too few boxes of a kind for the plan (each tag is one physical box, placed once)."""
    return tags_in_order(registry, [step.box for step in steps])


def check_inputs(scenario: Scenario, camera: str, dry_run: bool, can_log: str | None, calibration: Calibration,
                 registry: TagRegistry, fault: FaultPlan | None, plan: Sequence[PlanStep] | None = None) -> None:
    """Everything that can be checked before the cell moves; HardwareError (one line) naming the first problem.

    With `plan` (the steps a PlanPlanner replays), the registry must tag a box for every placement.
    """
    if scenario.catalog_draw is not None:
        raise HardwareError(f"scenario '{scenario.name}' draws a new catalog every episode (catalog_draw), a training "
                            "distribution; the cell builds a fixed catalog: give a scenario without it")
    registry.check_scenario(scenario)
    if plan is not None:
        plan_tags(registry, plan)
    if scenario.buffer_size != len(calibration.buffer_slots):
        raise HardwareError(f"scenario buffer size {scenario.buffer_size} but the calibration has "
                            f"{len(calibration.buffer_slots)} buffer slots")
    if camera == "synthetic" and not dry_run:
        raise HardwareError("--camera synthetic shows simulated boxes: use it with --dry-run only")
    if camera not in ("synthetic", "realsense") and "%" not in camera and not Path(camera).exists():
        raise CameraError(f"cannot open video source {camera}: no such file")
    if fault is not None and not dry_run:
        raise HardwareError("faults can only be injected into the simulated arm (dry run)")
    if fault is not None and fault.kind in CAMERA_KINDS and camera != "synthetic":
        raise HardwareError(f"fault '{fault.kind}' is injected into the synthetic camera: use --camera synthetic")
    if can_log is not None:
        check_log_path(can_log)
    check_object_dictionaries(calibration.can)


def run_hardware_deploy(scenario: Scenario, planner: Planner, camera: str, dry_run: bool, can_log: str | None,
                        seed: int, progress: bool, calibration: Calibration | None = None,
                        registry: TagRegistry | None = None, can_interface: str | None = None,
                        can_channel: str | None = None, bitrate: int | None = None,
                        fault: FaultPlan | None = None, picture: str | None = None, judge: bool = True,
                        episodes: int = 1) -> dict:
    """Build `episodes` pallets on the cell (seeds `seed, seed + 1, ...`, one cell session each) through the
    placement loop: `{"summary", "episodes", "placements"}`.

    The summary has the keys every target reports (`pallet_suite.placement.loop`) and the cell's own:
    `status` "completed" only when every box is placed and the pile check holds, "unstable" when it
    does not, "safe_stop" (naming the joint or device and the reason) after any fault, "refused"
    when a tag, a pose or a placement's joint path (`pallet_suite.motion.reach`) cannot be trusted
    or carried out; with one pallet, every field of it (tool errors, latency, pile check, drive
    notes), with several, each pallet's under `episodes` and the first status that is not
    "completed". `fault` rehearses a fault on the simulated cell (dry runs only, every pallet);
    `judge` feeds the reached poses to the stability oracle; `picture` writes a PNG of the (last)
    run. A PlanPlanner places the plan's boxes only, and the summary says how many of its
    placements were executed and, if not all, which one stopped the run and why.
    """
    calibration = calibration or load_calibration()
    registry = registry or load_registry()
    plan = planner.steps if isinstance(planner, PlanPlanner) else None
    check_inputs(scenario, camera, dry_run, can_log, calibration, registry, fault, plan)
    bus = resolve_bus(can_interface, can_channel, bitrate, calibration.can.bitrate, dry_run)
    target = CellTarget(scenario, calibration, registry, camera, bus, dry_run, can_log, fault, plan, progress, judge)
    summary, played = run_placements(target, planner, episodes, seed)
    cells = [dict(e.extra) for e in played]
    rows = [[{**row, "episode": e.episode} for row in cell.pop("placements")] for e, cell in zip(played, cells)]
    placements = [row for episode_rows in rows for row in episode_rows]
    for e, cell in zip(played, cells):
        e.extra = cell
    first = next((i for i, c in enumerate(cells) if c["status"] != "completed"), len(cells) - 1)
    summary.update(cells[0] if episodes == 1 else {"status": cells[first]["status"],
                                                   "stop_reason": cells[first]["stop_reason"]})
    summary["end_reason"] = played[first].end_reason
    summary.update({"boxes_total": target.total, "dry_run": dry_run, "can": str(bus), "can_source": bus.source,
                    "bitrate": bus.bitrate, "can_log": can_log})
    if plan is not None:
        worst = min(played, key=lambda e: e.placed)
        reason = f"{worst.extra['status']}: {worst.extra['stop_reason']}" if worst.extra["stop_reason"] else \
            worst.extra["status"]
        summary.update(plan_outcome(len(plan), worst.placed, reason))
    report = {"summary": summary, "episodes": [e.as_dict() for e in played], "placements": placements}
    if picture is not None:
        from pallet_suite.hardware.report import save_run_picture

        summary["picture"] = str(save_run_picture({"summary": {**summary, **cells[-1]}, "placements": rows[-1]},
                                                  scenario, picture))
    return report
