"""The dry-run cell end to end (real preset: 9 boxes, synthetic camera, simulated CAN) and each injected fault.

Tolerance (stated in assets/calibration/cell.yaml): the simulated tool at every place is within
2 mm and 0.5 deg of the planned place pose (measured: under 0.1 mm, under 0.001 deg).
"""
from __future__ import annotations

import dataclasses
import json
import re

import can
import numpy as np
import pytest
from click.testing import CliRunner

from pallet_suite.hardware.deploy import run_hardware_deploy
from pallet_suite.hardware.errors import HardwareError
from pallet_suite.hardware.motion.calibration import Frame2D
from pallet_suite.hardware.sim.faults import KINDS, FaultPlan
from pallet_suite.cli import main
from tests.hardware.buslog import assert_safe_stop


@pytest.mark.parametrize("drives,log_name", [("fast_calibration", "cell.blf"), ("standard_calibration", "cell.log")])
def test_dry_run_places_all_nine_boxes_within_tolerance_on_a_stable_pile(drives, log_name, request, real, floor_first,
                                                                          registry, channel, tmp_path):
    fast_calibration = request.getfixturevalue(drives)
    log = tmp_path / log_name
    report = run_hardware_deploy(real, floor_first, camera="synthetic", can_interface="virtual", can_channel=channel,
                                 dry_run=True, can_log=str(log), seed=0, progress=False,
                                 calibration=fast_calibration, registry=registry, picture=str(tmp_path / "run.png"))
    summary, placements = report["summary"], report["placements"]
    assert summary["pile_stable"] is True and summary["unstable_boxes"] == []
    assert all(p["pile"]["stable"] and p["pile"]["reason"] is None for p in placements)
    assert (tmp_path / "run.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert summary["status"] == "completed"
    assert summary["boxes_placed"] == summary["boxes_total"] == 9
    assert sorted(p["tag"] for p in placements) == list(range(9))
    assert summary["all_within_tolerance"]
    assert summary["max_position_error_mm"] <= summary["tolerance_mm"] == 2.0
    assert summary["max_yaw_error_deg"] <= summary["tolerance_deg"] == 0.5
    assert summary["utilization"] == pytest.approx(real.max_reachable_utilization)
    for p in placements:
        assert p["placed"] and p["within_tolerance"]
        assert len(p["planned"]) == 3 and len(p["achieved"]) == 3
    frames = list(can.LogReader(str(log)))
    sent = [m for m in frames if not m.is_rx]
    # Each box: 6 moves x 6 drives x 2 RPDO1 frames (set-point edge, then its release), plus the suction valve.
    assert sum(0x200 < m.arbitration_id < 0x280 for m in sent) >= 9 * 6 * 6 * 2
    assert sum(m.arbitration_id == 0x200 + fast_calibration.can.gripper_node_id for m in sent) >= 9 * 2
    assert any(m.arbitration_id == 0x181 for m in frames if m.is_rx)  # TPDO1 feedback was logged too


# Every fault kind a dry run can rehearse: who the report must name and why.
FAULT_TABLE = {
    "drive_fault": ("shoulder_pan_joint", r"drive fault: EMCY 0x2310 \(continuous over-current\)"),
    "heartbeat_loss": ("shoulder_pan_joint", r"heartbeat lost"),
    "stalled_feedback": ("shoulder_pan_joint", r"feedback stalled"),
    "position_limit": ("shoulder_pan_joint", r"position limit active"),
    "vacuum_loss": ("gripper", r"vacuum lost while holding a box"),
    "bus_off": ("CAN bus", r"the controller went bus-off \(error frame 0x00000040 \(bus-off\)\)|"
                           r"the controller cannot send \(CAN controller is bus-off"),
    "interrupt": (None, r"interrupted by the operator \(Ctrl-C\)"),
    "camera_error": ("camera", r"RuntimeError: camera driver: frame transfer failed"),
    "camera_dropout": ("camera", r"no frame: no frame from the camera for 1.0 s"),
    "controller_death": ("controller", r"controller died .* left them in FAULT"),
    "quick_stop_ignored": ("shoulder_lift_joint", r"EMCY 0x2310"),
    "valve_stuck": ("gripper", r"did not report off"),
    "gripper_emcy": ("gripper", r"EMCY 0x2300"),
    "gripper_silent": ("gripper", r"feedback stalled|heartbeat lost"),
    "encoder_glitch": ("shoulder_pan_joint", r"implausible position feedback"),
    "duplicate_node": ("shoulder_lift_joint", r"second node uses this node id"),
    "camera_blocks": ("camera", r"camera read is blocked"),
}
# A stop whose read-back cannot confirm every device: the valve that no longer follows, and a dead
# controller that can read nothing back.
UNCONFIRMED = {"valve_stuck", "controller_death"}
# Faults of the end of a run, rehearsed on their own below.
AT_SHUTDOWN = {"shutdown_abort"}
# A drive that ignores the quick stop gets the next measure (disable voltage): more than read-backs follow.
ESCALATED = {"quick_stop_ignored"}


def test_the_fault_table_covers_every_kind():
    assert set(FAULT_TABLE) | AT_SHUTDOWN == set(KINDS)


# A 10 deg glitch is implausible at the cell's own joint speed, not at the 4x speed the other rows run at.
AT_CELL_SPEED = {"encoder_glitch"}


@pytest.mark.parametrize("kind", sorted(FAULT_TABLE))
def test_every_fault_ends_in_a_safe_stop_with_nothing_sent_after(kind, real, first_fit, fast_calibration, registry,
                                                                 channel, tmp_path, request):
    joint, reason = FAULT_TABLE[kind]
    log = tmp_path / "fault.log"
    calibration = request.getfixturevalue("calibration") if kind in AT_CELL_SPEED else fast_calibration
    report = run_hardware_deploy(real, first_fit, camera="synthetic", can_interface="virtual", can_channel=channel,
                                 dry_run=True, can_log=str(log), seed=0, progress=False,
                                 calibration=calibration, registry=registry,
                                 fault=FaultPlan.parse(f"{kind}@1"), judge=False)
    summary = report["summary"]
    assert summary["status"] == ("stop_unconfirmed" if kind in UNCONFIRMED else "safe_stop")
    assert summary["end_reason"] == report["episodes"][0]["end_reason"] == "safe_stop"
    assert summary["stop_joint"] == joint
    assert re.search(reason, summary["stop_reason"]), summary["stop_reason"]
    assert summary["boxes_placed"] == 1  # the fault struck during (or just before) the second box
    if kind in ESCALATED:
        assert summary["stop_confirmed"] and any("disable voltage" in line for line in summary["stop_disobeyed"])
        return
    if kind not in UNCONFIRMED:
        assert summary["stop_confirmed"]
        assert_safe_stop(log)
        return
    assert not summary["stop_confirmed"] and summary["stop_disobeyed"]
    if kind == "valve_stuck":
        return
    # A dead controller sends nothing more: the drives stop on their own (heartbeat consumer, EMCY 0x8130).
    frames = list(can.LogReader(str(log)))
    last_sent = max(i for i, m in enumerate(frames) if not m.is_rx)
    emcy = {m.arbitration_id for m in frames[last_sent:] if 0x80 < m.arbitration_id < 0x100
            and bytes(m.data[:2]) == bytes([0x30, 0x81])}
    assert emcy == {0x80 + n for n in range(1, 7)}


def test_a_failed_shutdown_after_the_last_box_is_a_safe_stop_not_completed(real, floor_first, fast_calibration,
                                                                          registry, channel):
    """Every box placed, then a drive aborts the write that ends its heartbeat consumer: every other drive is
    still shut down and read back, and the run says safe_stop naming the drive, not completed."""
    report = run_hardware_deploy(real, floor_first, camera="synthetic", can_interface="virtual", can_channel=channel,
                                 dry_run=True, can_log=None, seed=0, progress=False, calibration=fast_calibration,
                                 registry=registry, fault=FaultPlan.parse("shutdown_abort@0"), judge=False)
    summary = report["summary"]
    assert summary["boxes_placed"] == summary["boxes_total"]
    assert summary["status"] == "safe_stop" and summary["end_reason"] == "safe_stop"
    assert summary["stop_joint"] is not None


def test_synthetic_camera_needs_dry_run(real, first_fit, fast_calibration):
    with pytest.raises(HardwareError, match="--dry-run only"):
        run_hardware_deploy(real, first_fit, camera="synthetic", can_interface="socketcan", can_channel="can0",
                            dry_run=False, can_log=None, seed=0, progress=False, calibration=fast_calibration)


DEPLOY = ["deploy", "--target", "hardware", "--preset", "real", "--planner", "dbl"]


@pytest.mark.parametrize("args,env,message", [
    (["--camera", "clip.mp4", "--can-interface", "virtual"], {}, "has no real drives on it: add --dry-run"),
    (["--camera", "none.mp4", "--dry-run"], {}, "cannot open video source"),
    (["--camera", "synthetic", "--dry-run", "--can-log", "x.txt"], {}, "must be .log (candump), .asc or .blf"),
    (["--dry-run", "--can-interface", "socketcan"], {},
     "--dry-run simulates the drives on python-can's 'virtual' bus, but the --can-interface option chose interface "
     "'socketcan'"),
    (["--dry-run"], {"CAN_INTERFACE": "socketcan"}, "but the CAN_INTERFACE environment variable chose interface 'socketcan'"),
    (["--dry-run", "--inject-fault", "gremlins"], {}, "fault kind must be one of"),
    (["--dry-run", "--inject-fault", "bus_off@x"], {}, "KIND@BOX with BOX a number"),
    (["--camera", "clip.mp4", "--inject-fault", "bus_off"], {}, "faults can only be injected into the simulated"),
    (["--dry-run", "--tags", "none.yaml"], {}, "tag registry"),
    (["--dry-run", "--calibration", "none.yaml"], {}, "not found"),
])
def test_cli_bad_inputs_are_one_line_and_exit_2_before_any_prompt(args, env, message, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "clip.mp4").write_bytes(b"")
    result = CliRunner(env={"CAN_INTERFACE": None, **env}).invoke(main, DEPLOY + args)
    assert result.exit_code == 2, result.output
    assert message in result.output and "Move the real arm" not in result.output
    assert len(result.output.strip().splitlines()) == 1


def test_cli_confirms_a_real_run_after_the_checks_naming_the_bus(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "clip.mp4").write_bytes(b"")
    result = CliRunner(env={"CAN_INTERFACE": "socketcan", "CAN_CHANNEL": "can1"}).invoke(
        main, DEPLOY + ["--camera", "clip.mp4", "--bitrate", "250000"], input="n\n")
    assert "Move the real arm on socketcan:can1 (250000 bit/s, from the CAN_INTERFACE environment variable)?" in result.output
    assert result.exit_code == 1 and "Aborted" in result.output


def test_cli_rehearsed_fault_exits_3_with_the_reason(tmp_path):
    log = tmp_path / "fault.asc"
    result = CliRunner().invoke(main, DEPLOY + ["--dry-run", "--inject-fault", "vacuum_loss@0", "--can-log", str(log),
                                                "--no-pile-check"])
    assert result.exit_code == 3, result.output
    assert "error: safe_stop: vacuum lost while holding a box" in result.output
    assert_safe_stop(log)


# Every rehearsed fault from the CLI, at the first box and a later one, and bus_off at each of boxes 0-4 at
# the cell's own speed: there its 0.2 s window falls where nothing is sent (the faster joints of cell_fast
# send often enough for a send to fail in it), and it must stop the arm all the same (issue 23).
# The default run has the bus-off at boxes 0 and 2, where it used to pass unnoticed (every kind already runs
# through the fault table above); the whole CLI matrix, every kind at boxes 0 and 2 and the bus-off at 0-4,
# runs with `make test-slow` (about 3 minutes of mostly real-time arm motion).
CLI_FAULTS = [pytest.param(kind, box, id=f"{kind}@{box}",
                           marks=() if kind == "bus_off" and box in (0, 2) else pytest.mark.slow)
              for kind in sorted(KINDS) for box in ((0, 1, 2, 3, 4) if kind == "bus_off" else (0, 2))]
CLI_AT_CELL_SPEED = {*AT_CELL_SPEED, "bus_off"}


@pytest.mark.parametrize("kind,box", CLI_FAULTS)
def test_cli_every_rehearsed_fault_ends_in_a_safe_stop(kind, box):
    from pallet_suite.commands.deploy import EXIT_CODES

    calibration = "cell" if kind in CLI_AT_CELL_SPEED else "cell_fast"
    result = CliRunner().invoke(main, DEPLOY + ["--dry-run", "--camera", "synthetic", "--calibration", calibration,
                                                "--inject-fault", f"{kind}@{box}", "--no-pile-check", "--json"])
    summary = json.loads(result.stdout)["summary"]
    status = "stop_unconfirmed" if kind in UNCONFIRMED else "safe_stop"
    assert (result.exit_code, summary["status"], summary["end_reason"]) == (EXIT_CODES[status], status, "safe_stop"), \
        result.stderr[-600:]
    assert summary["boxes_placed"] == (summary["boxes_total"] if kind in AT_SHUTDOWN else box)
    if kind in FAULT_TABLE:
        joint, reason = FAULT_TABLE[kind]
        assert summary["stop_joint"] == joint and re.search(reason, summary["stop_reason"]), summary["stop_reason"]


@pytest.mark.slow
def test_cli_dry_run_with_a_registry_planner(tmp_path):
    log = tmp_path / "cli.asc"
    result = CliRunner().invoke(main, ["deploy", "--target", "hardware", "--preset", "real", "--planner", "dbl",
                                       "--camera", "synthetic", "--dry-run", "--can-log", str(log), "--json"])
    assert result.exit_code == 0, result.output
    summary = json.loads(result.output)["summary"]
    assert summary["boxes_placed"] >= 1 and summary["all_within_tolerance"]
    assert log.stat().st_size > 0


def test_unknown_fault_kind_is_refused():
    with pytest.raises(HardwareError, match="fault kind must be one of"):
        FaultPlan("gremlins", joint=0)


def test_an_unreachable_place_ends_the_run_refused_with_its_message(real, first_fit, fast_calibration, registry,
                                                                     channel):
    far = dataclasses.replace(fast_calibration, pallet=Frame2D(np.array([0.7, -0.305, -0.40]), 0.0))
    report = run_hardware_deploy(real, first_fit, camera="synthetic", can_interface="virtual", can_channel=channel,
                                 dry_run=True, can_log=None, seed=0, progress=False, calibration=far,
                                 registry=registry)
    summary = report["summary"]
    assert summary["status"] == "refused"
    assert "outside the workspace" in summary["stop_reason"] or "no IK solution" in summary["stop_reason"]
    assert summary["boxes_placed"] == 0 and summary["stop_joint"] is None


SHIPPED_PLAN = "assets/plans/real_three.json"  # two 12x12x8 cartons on the floor, a 12x12x6 on the first


def test_cli_dry_run_replays_the_shipped_plan_in_order(tmp_path):
    log = tmp_path / "plan.log"
    result = CliRunner().invoke(main, ["deploy", "--target", "hardware", "--plan", SHIPPED_PLAN, "--camera",
                                       "synthetic", "--dry-run", "--can-log", str(log), "--json"])
    assert result.exit_code == 0, result.output
    report = json.loads(result.stdout)
    summary, placements = report["summary"], report["placements"]
    assert summary["status"] == "completed" and summary["boxes_placed"] == summary["boxes_total"] == 3
    assert (summary["plan_placements"], summary["plan_executed"], summary["plan_not_executed"]) == (3, 3, None)
    assert [(p["tag"], p["cell"], p["orientation"]) for p in placements] == [
        (0, [0, 0, 0], 0), (1, [12, 0, 0], 0), (2, [0, 0, 8], 0)]
    assert summary["all_within_tolerance"] and summary["pile_stable"] is True
    assert log.stat().st_size > 0


def test_a_plan_placement_that_cannot_be_executed_is_named(real, fast_calibration, registry, channel):
    from pallet_suite.planners.plan_replay import PlanPlanner, load_checked_plan

    far = dataclasses.replace(fast_calibration, pallet=Frame2D(np.array([0.7, -0.305, -0.40]), 0.0))
    _, steps = load_checked_plan(SHIPPED_PLAN)
    report = run_hardware_deploy(real, PlanPlanner(steps), camera="synthetic", can_interface="virtual",
                                 can_channel=channel, dry_run=True, can_log=None, seed=0, progress=False,
                                 calibration=far, registry=registry)
    summary = report["summary"]
    assert summary["status"] == "refused" and summary["plan_executed"] == 0
    assert summary["plan_not_executed"].startswith("placements[0] of 3 and after were not executed: refused: ")


def _plan_file(folder, boxes: list[dict], preset: str = "real") -> str:
    """A plan putting each box of `boxes` on the floor corner cells of the real pallet, in turn."""
    cells = [[0, 0], [12, 0], [0, 12], [12, 12]]
    path = folder / "plan.json"
    path.write_text(json.dumps({"preset": preset, "placements": [
        {"box": box, "cell": cell, "orientation": 0} for box, cell in zip(boxes, cells)]}))
    return str(path)


HEAVY6 = {"size": [12, 12, 6], "density": 1200, "rigidity": 3}  # one tag in the bundled registry


def _overhang_plan(folder) -> str:
    """A plan that fits the grid but topples: the 12x12x6 carton rests on a third of a 12x12x8 one."""
    light8 = {"size": [12, 12, 8], "density": 400, "rigidity": 3}
    path = folder / "overhang.json"
    path.write_text(json.dumps({"preset": "real", "placements": [
        {"box": light8, "cell": [0, 0], "orientation": 0}, {"box": HEAVY6, "cell": [8, 0], "orientation": 0}]}))
    return str(path)


@pytest.mark.parametrize("args,message", [
    (lambda d: ["--plan", _plan_file(d, [HEAVY6, HEAVY6])],
     "the plan needs more boxes than tag registry"),
    (lambda d: ["--plan", _plan_file(d, [HEAVY6]), "--preset", "real"], "drop --preset"),
    (lambda d: ["--plan", _plan_file(d, [HEAVY6]), "--planner", "dbl"], "drop --planner"),
    (lambda d: ["--plan", _plan_file(d, [{**HEAVY6, "size": [12, 12, 24]}])], "larger than the pallet"),
    (lambda d: ["--plan", _plan_file(d, [HEAVY6], preset="quick")], "does not match scenario 'quick'"),
    (lambda d: ["--plan", _overhang_plan(d)], "placements[1] is unstable under physics"),
])
def test_cli_bad_plans_are_refused_before_the_prompt(args, message, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "clip.mp4").write_bytes(b"")
    argv = ["deploy", "--target", "hardware", "--camera", "clip.mp4", "--can-interface", "socketcan"] + args(tmp_path)
    result = CliRunner().invoke(main, argv, input="y\n")
    assert result.exit_code == 2, result.output
    assert message in result.output and "Move the real arm" not in result.output
    assert len(result.output.strip().splitlines()) == 1


def test_ctrl_c_ends_the_whole_run_not_only_the_pallet(real, floor_first, fast_calibration, registry, channel):
    """Three pallets asked for, the operator presses Ctrl-C during the first: one pallet, safe-stopped, and no
    second cell session started."""
    report = run_hardware_deploy(real, floor_first, camera="synthetic", can_interface="virtual", can_channel=channel,
                                 dry_run=True, can_log=None, seed=0, progress=False, calibration=fast_calibration,
                                 registry=registry, fault=FaultPlan.parse("interrupt@1"), judge=False, episodes=3)
    assert [e["end_reason"] for e in report["episodes"]] == ["safe_stop"]
    assert report["summary"]["episodes"] == 1 and report["summary"]["status"] == "safe_stop"
    assert "Ctrl-C" in report["summary"]["stop_reason"]
