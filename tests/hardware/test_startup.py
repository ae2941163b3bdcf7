"""Portable start-up: standard drives with their own EDS, and every start-up fault as one line with drives disabled."""
from __future__ import annotations

import re

import numpy as np
import pytest

from pallet_suite.hardware.can.bus import BusConfig
from pallet_suite.hardware.can.cia402 import DRIVE_EDS, STANDARD_DRIVE_EDS
from pallet_suite.hardware.cell import open_cell
from pallet_suite.hardware.errors import BusError, CalibrationError
from pallet_suite.hardware.sim.arm import SimulatedArm
from pallet_suite.hardware.sim.standard_drive import StandardDrive
from tests.hardware.conftest import edited_calibration, nd402_cell


def _bus(channel: str) -> BusConfig:
    return BusConfig("virtual", channel, 500000, "test")


def _one_line(exc: pytest.ExceptionInfo) -> str:
    text = str(exc.value)
    assert "\n" not in text
    return text


def test_a_cell_of_standard_drives_starts_and_moves(standard_calibration, arm, channel):
    with open_cell(standard_calibration, arm, _bus(channel), dry_run=True) as cell:
        assert all(isinstance(d, StandardDrive) for d in cell.sim.drives)
        assert [d.state for d in cell.sim.drives] == ["OPERATION ENABLED"] * 6
        assert all(d.mode == 1 for d in cell.sim.drives)
        notes = " ".join(cell.driver.notes)
        assert notes.count("no software position limits (0x607D)") == 6
        assert notes.count("no heartbeat consumer (0x1016)") == 6
        target = standard_calibration.home + np.array([0.3, -0.2, 0.25, 0.1, -0.1, 0.5])
        reached = cell.driver.move(target)
        assert np.allclose(reached, target, atol=2e-6)
        assert np.allclose(cell.sim.joint_positions, target, atol=2e-6)  # wrist 3 counts backwards
        assert cell.sim.drives[5].counts < 0 < target[5]


def _started_elsewhere(calibration, arm, channel, sim_layout, prepare=lambda sim: None):
    """Simulate drives as `sim_layout` says while the controller believes `calibration`; BusError expected."""
    sim = SimulatedArm(arm, calibration.home, channel, sim_layout)
    prepare(sim)
    sim.start()
    try:
        with pytest.raises(BusError) as exc:
            open_cell(calibration, arm, _bus(channel), dry_run=False)
        return exc, sim
    finally:
        sim.close()


def _all_disabled(sim) -> bool:
    return all(d.state == "SWITCH ON DISABLED" for d in sim.drives)


def test_an_sdo_abort_names_node_object_and_meaning_and_leaves_drives_disabled(calibration, standard_calibration,
                                                                                arm, channel):
    # The controller is told the drives have this project's EDS (with 0x1016); they are standard drives.
    exc, sim = _started_elsewhere(calibration, arm, channel, standard_calibration.can)
    assert re.fullmatch(r"drive 'shoulder_pan_joint' \(node 1\): SDO write of \d+ to 0x1016:01 aborted with "
                        r"0x06020000 \(Object does not exist\)", _one_line(exc))
    assert _all_disabled(sim)


def test_an_eds_without_a_mandatory_object_is_refused_before_any_traffic(tmp_path, arm, channel):
    text = STANDARD_DRIVE_EDS.read_text()
    start = text.index("[6041]")
    broken = tmp_path / "no_statusword.eds"
    broken.write_text(text[:start] + text[text.index("[6060]"):])
    calibration = edited_calibration(tmp_path, lambda data: nd402_cell(data, broken))
    with pytest.raises(BusError) as exc:
        open_cell(calibration, arm, _bus(channel), dry_run=False)
    assert _one_line(exc) == ("drive 'shoulder_pan_joint' (node 1): its object dictionary no_statusword.eds lacks "
                              "the mandatory object 0x6041 (statusword)")


def test_a_device_that_is_not_a_cia_402_drive_is_refused(tmp_path, arm, channel):
    io_module = tmp_path / "profile401.eds"
    io_module.write_text(STANDARD_DRIVE_EDS.read_text().replace("DefaultValue=0x00020192", "DefaultValue=0x00000191"))
    calibration = edited_calibration(tmp_path, lambda data: nd402_cell(data, io_module))
    exc, sim = _started_elsewhere(calibration, arm, channel, calibration.can)
    assert _one_line(exc) == ("drive 'shoulder_pan_joint' (node 1): device type 0x1000:00 is 0x00000191, "
                              "profile 401 instead of 402: not a CiA 402 drive")
    assert _all_disabled(sim)


def test_heartbeat_loss_during_start_up_is_named_and_every_drive_disabled(calibration, arm, channel):
    def stop_beating_when_enabled(sim):
        drive = sim.drives[2]
        drive.node.add_write_callback(lambda index, **_: index == 0x6060 and drive.lose_heartbeat())

    exc, sim = _started_elsewhere(calibration, arm, channel, calibration.can, stop_beating_when_enabled)
    assert re.fullmatch(r"drive 'elbow_joint' \(node 3\): heartbeat lost \(last \d+ ms ago, limit 300 ms\) "
                        r"during start-up", _one_line(exc))
    assert _all_disabled(sim)


def test_a_missing_eds_file_is_a_calibration_error(tmp_path):
    def edit(data):
        data["can"]["drives"][3]["eds"] = "vendor/missing.eds"

    with pytest.raises(CalibrationError, match=r"can.drives\[3\].eds': .*vendor/missing.eds not found"):
        edited_calibration(tmp_path, edit)


def test_bundled_calibrations_name_their_drives(calibration):
    from pallet_suite.hardware.motion.calibration import load_calibration
    from pallet_suite.scenario import ASSETS_DIR

    assert {d.eds for d in calibration.can.drives} == {DRIVE_EDS}
    nd402 = load_calibration(ASSETS_DIR / "calibration" / "cell_nd402.yaml")
    assert {d.eds for d in nd402.can.drives} == {STANDARD_DRIVE_EDS}
    assert nd402.can.drives[5].counts_per_rad == pytest.approx(-131072 * 100 / (2 * np.pi))
