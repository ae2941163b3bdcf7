"""Transport in the labels: with a scenario's `transport: {k: ...}` a stable cell whose column fails the
EUMOS 40509 acceleration test at k is infeasible; without the key the labels are stability alone."""
import numpy as np
import pytest

from pallet_suite.boxes import Box
from pallet_suite.errors import PalletError
from pallet_suite.labelling.labeller import LabelConfig, Labeller, transport_column
from pallet_suite.physics.transport import pallet_verdict
from pallet_suite.plan import PlanStep
from pallet_suite.scenario import load_scenario, parse_scenario
from pallet_suite.simulate import build_state

LIGHT = Box((6, 6, 6), 200, 0.5)
HEAVY = Box((6, 6, 6), 5000, 3)
K = 0.4


@pytest.fixture(scope="module")
def scenario():
    """The paper's physics on a 24 x 24 x 30 in pallet, mu = 0.5 box on box and box on pallet, tested at K g
    (the transport tests' case table: a tall column of light boxes fails near 0.25 g, one heavy box
    on the floor slides only above 0.5 g)."""
    data = load_scenario(preset="paper").to_dict()
    data.update(name="transport-labels", pallet={"length": 24, "width": 24, "max_height": 30, "resolution": 1},
                boxes=[{**box.to_dict(), "count": 8} for box in (HEAVY, LIGHT)], transport={"k": K})
    data["physics"]["friction"] = {"box_box": 0.5, "box_pallet": 0.5}
    return parse_scenario(data)


@pytest.fixture(scope="module")
def stack(scenario):
    """Three light boxes stacked at cell (9, 9): 18 in tall on a 6 in footprint."""
    return build_state(scenario, [PlanStep(LIGHT, (9, 9), 0)] * 3)


@pytest.fixture(scope="module")
def cells(stack):
    """The top of the stack and two floor cells away from it (labelling only these keeps the test short)."""
    cells = np.zeros(stack.shape[:2], dtype=bool)
    cells[9, 9] = cells[0, 0] = cells[18, 0] = True
    return cells


def test_a_box_stable_on_a_tall_narrow_stack_fails_the_transport_test(scenario, stack, cells):
    gravity = Labeller.for_scenario(scenario, LabelConfig(transport=False)).label(stack, LIGHT, 0, cells=cells)
    transport = Labeller.for_scenario(scenario).label(stack, LIGHT, 0, cells=cells)
    assert gravity.feasible[9, 9] and gravity.feasible[0, 0] and not gravity.unsafe.any()
    assert not transport.feasible[9, 9] and transport.unsafe[9, 9]  # a 24-in column of light boxes
    assert transport.feasible[0, 0] and transport.feasible[18, 0]    # one light box on the floor holds
    assert not pallet_verdict(transport_column(stack, stack.candidate(LIGHT, 0, 9, 9)), K)["passed"]
    # Every floor cell has the same one-box column, tested once; the stack's top is the other column.
    assert transport.transport_tests == 2
    assert (transport.feasible == (gravity.feasible & ~transport.unsafe)).all()
    assert (transport.simulated == gravity.simulated).all() and transport.sims == gravity.sims


def test_the_column_is_the_box_and_what_carries_it_at_the_pallet_corner(scenario, stack):
    placed = stack.candidate(LIGHT, 0, 9, 9)
    column = transport_column(stack, placed)
    assert [p.box for p in column.placed] == [LIGHT] * 4
    assert [p.cell for p in column.placed] == [(0, 0, 0), (0, 0, 6), (0, 0, 12), (0, 0, 18)]
    metres = scenario.metres_per_unit * scenario.resolution
    assert column.poses[:3, :2] == pytest.approx(stack.poses[:, :2] - 9 * metres, abs=1e-9)
    alone = transport_column(stack, stack.candidate(LIGHT, 0, 18, 0))
    assert [p.cell for p in alone.placed] == [(0, 0, 0)]


def test_without_a_transport_key_the_labels_are_stability_alone(scenario, stack, cells):
    plain = parse_scenario({k: v for k, v in scenario.to_dict().items() if k != "transport"})
    assert plain.transport_k is None
    without = Labeller.for_scenario(plain).label(stack, LIGHT, 0, cells=cells)
    off = Labeller.for_scenario(scenario, LabelConfig(transport=False)).label(stack, LIGHT, 0, cells=cells)
    assert not without.unsafe.any() and without.transport_tests == 0
    for field in ("feasible", "simulated", "labelled", "unreachable"):
        assert (getattr(without, field) == getattr(off, field)).all(), field
    assert without.sims == off.sims and without.feasible[9, 9]


def test_transport_must_be_a_bool():
    with pytest.raises(PalletError, match="transport"):
        LabelConfig(transport="yes")
