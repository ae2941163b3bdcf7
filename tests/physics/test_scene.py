"""The shared box model (`pallet_suite.physics.scene`): a load on a crush lid that it does not crush stays on it."""
from pallet_suite.boxes import Box
from pallet_suite.pallet import PalletState
from pallet_suite.physics.oracle import SettleConfig, StabilityOracle, commit
from pallet_suite.physics.scene import box_physics

SOFT = Box((12, 12, 6), 150, 0.5)     # the real preset's soft carton: its top bears 232 N
HEAVY = Box((12, 12, 6), 1200, 3)     # its heavy one: 167 N


def test_a_carton_on_a_lid_it_does_not_crush_neither_sinks_into_it_nor_creeps(real):
    """Before the lid's joint carried the box's inertia, the heavy carton pressed on the 74 g lid alone:
    it sank 0.31 in (62 % of the sink threshold) into a lid it does not crush, and the lid crept down
    0.4 mm/s under it (1.25 mm after 3 s)."""
    assert box_physics(real, HEAVY, 0).mass * 9.81 < box_physics(real, SOFT, 0).crush_capacity_n
    state = PalletState(real)
    oracle = StabilityOracle(real, SettleConfig(max_time=3.0, early_exit=False))
    commit(state, state.candidate(SOFT, 0, 0, 0), oracle.judge(state, state.candidate(SOFT, 0, 0, 0)))
    verdict = oracle.judge(state, state.candidate(HEAVY, 0, 0, 0))
    assert verdict.stable and verdict.sink < 0.15 and verdict.tilt_deg < 0.5, verdict.as_dict()
    soft_lid = verdict.settled[0, 7]
    assert -0.00025 < soft_lid <= 0.0, soft_lid   # metres of crush after 3 s under the carton
