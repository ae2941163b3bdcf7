"""The controller's own bus-off is a safety stop whether or not a send fails inside it (issue 23)."""
from __future__ import annotations

import time

import can
import pytest

from pallet_suite.hardware.can.bus import BusConfig, CanLink
from pallet_suite.hardware.can.controller import CAN_ERR_BUSOFF, ControllerWatch
from pallet_suite.hardware.errors import SafetyStop

CAN_ERR_CRTL = 0x004  # controller problems (error passive, overflow): not a bus-off


def test_a_bus_off_while_nothing_is_sent_stops_the_arm_at_the_next_check(cell):
    cell.driver.check()
    cell.link.network.bus_off(0.05)
    time.sleep(0.15)  # the window passes with nothing sent: no send can fail in it
    assert cell.link.network.controller_state() is can.BusState.ACTIVE
    with pytest.raises(SafetyStop, match=r"the controller went bus-off \(error frame 0x00000040 \(bus-off\)\)"):
        cell.driver.check()
    assert cell.driver.stopped is not None and cell.driver.stopped.joint == "CAN bus"


def test_error_frames_the_interface_delivers_are_noticed(channel):
    link = CanLink(BusConfig("virtual", channel, 500000, "test"))
    other = can.Bus(interface="virtual", channel=channel)
    try:
        other.send(can.Message(arbitration_id=CAN_ERR_CRTL, is_error_frame=True, dlc=8, data=bytes(8)))
        time.sleep(0.2)
        link.controller.check()  # an error-passive report is no bus-off
        other.send(can.Message(arbitration_id=CAN_ERR_BUSOFF, is_error_frame=True, dlc=8, data=bytes(8)))
        deadline = time.monotonic() + 2.0
        while link.controller.fault is None and time.monotonic() < deadline:
            time.sleep(0.01)
        with pytest.raises(SafetyStop, match="went bus-off"):
            link.controller.check()
    finally:
        other.shutdown()
        link.close()


@pytest.mark.parametrize("state,stops", [(can.BusState.ERROR, True), (can.BusState.PASSIVE, False),
                                         (can.BusState.ACTIVE, False)])
def test_the_controller_state_error_is_a_stop(state, stops):
    watch = ControllerWatch(lambda: state)
    if not stops:
        watch.check()
        return
    with pytest.raises(SafetyStop, match=r"went bus-off \(controller state ERROR\)"):
        watch.check()
    watch.state = lambda: can.BusState.ACTIVE
    with pytest.raises(SafetyStop):  # latched: a controller that came back still stops the arm
        watch.check()
