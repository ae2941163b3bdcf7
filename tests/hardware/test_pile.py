"""The pile check judges the poses the arm reached: a box let go half off its support is caught."""
from __future__ import annotations

from pallet_suite.hardware.pile import Executed, judge_pile
from pallet_suite.pallet import PalletState


def _centre(placed, scenario) -> tuple[float, float]:
    scale = scenario.metres_per_unit * scenario.resolution
    return ((placed.cell[0] + placed.extent[0] / 2) * scale, (placed.cell[1] + placed.extent[1] / 2) * scale)


def test_reached_poses_decide_the_verdict(real):
    state = PalletState(real)
    base = state.candidate(real.boxes[0], 0, 0, 0)  # 12 x 12 x 8 in on the floor
    state.add(base)
    top = state.candidate(real.boxes[8], 0, 0, 0)  # 12 x 12 x 4 in on it
    exact = [Executed(base, _centre(base, real), 0.0), Executed(top, _centre(top, real), 0.0)]
    assert [v["stable"] for v in judge_pile(real, exact)] == [True, True]
    x, y = _centre(top, real)
    overhanging = [exact[0], Executed(top, (x + 0.2, y), 0.0)]  # released 20 cm off: its centre beyond the edge
    verdicts = judge_pile(real, overhanging)
    assert verdicts[0]["stable"] and not verdicts[1]["stable"]
    assert verdicts[1]["reason"] in ("tilt", "drift")
