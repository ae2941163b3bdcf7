"""The simulated CiA 402 drive speaks the real protocol: canopen's stock BaseNode402 drives it on the virtual bus."""
from __future__ import annotations

import threading
import time

import canopen
import pytest
from canopen.profiles.p402 import BaseNode402

from pallet_suite.hardware.can import cia402 as c
from pallet_suite.hardware.can.bus import NOTIFIER_CYCLE_S
from pallet_suite.hardware.sim.drive import SimulatedDrive


@pytest.fixture
def drive_and_master(channel):
    """One simulated drive (node 7, ticked every 5 ms, TPDO every 10 ms) and a BaseNode402 controlling it."""
    drive_net, master_net = canopen.Network(), canopen.Network()
    drive_net.NOTIFIER_CYCLE = master_net.NOTIFIER_CYCLE = NOTIFIER_CYCLE_S
    drive_net.connect(interface="virtual", channel=channel)
    master_net.connect(interface="virtual", channel=channel)
    drive = SimulatedDrive(drive_net, 7, 1e5, position=0.25)
    drive.power_on()
    stop = threading.Event()

    def tick():
        last, count = time.monotonic(), 0
        while not stop.is_set():
            now = time.monotonic()
            drive.step(now - last)
            last = now
            if count % 2 == 0:
                drive.publish()
            count += 1
            stop.wait(0.005)

    thread = threading.Thread(target=tick, daemon=True)
    thread.start()
    node = BaseNode402(7, str(c.DRIVE_EDS))
    master_net.add_node(node)
    node.nmt.wait_for_heartbeat(1.0)
    node.setup_402_state_machine(read_pdos=True)
    node.nmt.state = "OPERATIONAL"
    node.tpdo[1].wait_for_reception(1.0)
    yield drive, node
    stop.set()
    thread.join()
    drive.node.nmt.stop_heartbeat()
    master_net.disconnect()
    drive_net.disconnect()


def _profile_move(node: BaseNode402, counts: int, timeout: float = 3.0) -> None:
    node.rpdo[1]["Target position"].raw = counts
    node.controlword = c.CW_ENABLE_OPERATION | c.CW_NEW_SETPOINT | c.CW_CHANGE_IMMEDIATELY
    deadline = time.monotonic() + timeout
    while not node.statusword & c.SW_SETPOINT_ACK:
        assert time.monotonic() < deadline
        node.check_statusword()
    node.controlword = c.CW_ENABLE_OPERATION
    node.check_statusword()
    node.check_statusword()
    while not (node.statusword & c.SW_TARGET_REACHED and node.tpdo_values[0x6064] == counts):
        assert time.monotonic() < deadline
        node.check_statusword()


def test_base_node_402_reaches_operation_enabled_and_moves(drive_and_master):
    drive, node = drive_and_master
    assert node.sdo[0x1000].raw == 0x00020192  # CiA 402 device type from the EDS
    assert node.state == "SWITCH ON DISABLED"
    node.op_mode = "PROFILED POSITION"
    assert node.op_mode == "PROFILED POSITION"
    node.state = "OPERATION ENABLED"
    assert node.state == "OPERATION ENABLED"
    assert node.tpdo_values[0x6064] == 25000  # 0.25 rad at 1e5 counts/rad
    _profile_move(node, 80000)
    assert drive.position == 80000
    assert abs(drive.angle - 0.8) < 1e-9
    node.state = "SWITCH ON DISABLED"
    node.check_statusword()
    assert node.state == "SWITCH ON DISABLED"


def test_set_point_outside_drive_limits_is_clamped_and_flagged(drive_and_master):
    drive, node = drive_and_master
    node.op_mode = "PROFILED POSITION"
    node.state = "OPERATION ENABLED"
    node.sdo[0x607D][2].raw = 50000
    node.rpdo[1]["Target position"].raw = 90000
    node.controlword = c.CW_ENABLE_OPERATION | c.CW_NEW_SETPOINT
    deadline = time.monotonic() + 1.0
    while not node.statusword & c.SW_INTERNAL_LIMIT:
        assert time.monotonic() < deadline
        node.check_statusword()
    assert drive.target == 50000


def test_drive_fault_sends_emcy_and_reports_fault(drive_and_master):
    drive, node = drive_and_master
    node.op_mode = "PROFILED POSITION"
    node.state = "OPERATION ENABLED"
    drive.inject_fault(0x7121)
    error = node.emcy.wait(0x7121, timeout=1.0)
    assert error is not None and error.code == 0x7121
    node.check_statusword()
    node.check_statusword()
    assert node.is_faulted()
    assert node.sdo[0x603F].raw == 0x7121


def test_heartbeat_loss_is_seen_by_the_stock_consumer(drive_and_master):
    drive, node = drive_and_master
    node.nmt.wait_for_heartbeat(0.5)
    drive.lose_heartbeat()
    time.sleep(0.1)
    with pytest.raises(canopen.nmt.NmtError):
        node.nmt.wait_for_heartbeat(0.3)


def _enabled(node: BaseNode402) -> None:
    node.op_mode = "PROFILED POSITION"
    node.state = "OPERATION ENABLED"


def test_fault_reset_follows_cia_402_with_the_stock_master(drive_and_master):
    drive, node = drive_and_master
    _enabled(node)
    drive.inject_fault(0x4310, persistent=True)  # over-temperature: the cause stays until the motor cools
    node.emcy.wait(0x4310, timeout=1.0)
    node.check_statusword()
    with pytest.raises(RuntimeError, match="Timeout"):
        node.reset_from_fault()  # the rising edge of bit 7 while the cause remains changes nothing
    node.check_statusword()
    assert drive.state == "FAULT" and node.is_faulted() and node.sdo[0x603F].raw == 0x4310
    drive.clear_fault_cause()
    node.reset_from_fault()
    assert node.state == "OPERATION ENABLED" and drive.state == "OPERATION ENABLED"
    assert node.sdo[0x603F].raw == 0 and node.sdo[0x1001].raw == 0


def test_heartbeat_consumer_faults_the_drive_when_the_controller_falls_silent(drive_and_master):
    drive, node = drive_and_master
    _enabled(node)
    node.sdo[0x1016][1].raw = (100 << 16) | 150  # consume node 100's heartbeat, 150 ms
    beat = node.network.send_periodic(0x700 + 100, [0x05], 0.05)
    time.sleep(0.3)
    assert drive.state == "OPERATION ENABLED"
    beat.stop()
    error = node.emcy.wait(c.EMCY_HEARTBEAT, timeout=1.0)
    assert error is not None and drive.state == "FAULT"
    node.check_statusword()
    node.check_statusword()
    assert node.is_faulted()
    with pytest.raises(RuntimeError, match="Timeout"):
        node.reset_from_fault()  # refused: the controller is still silent
    assert drive.state == "FAULT"
    beat = node.network.send_periodic(0x700 + 100, [0x05], 0.05)
    time.sleep(0.1)
    node.reset_from_fault()
    beat.stop()
    assert drive.state == "OPERATION ENABLED"
