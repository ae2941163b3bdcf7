"""`pallet bench physics`: milliseconds per stability check on pallets holding 0-40 boxes.

Piles come from seeded random stable play: random boxes and orientations dropped at the lowest
cells the heuristic mask allows, kept only when the oracle says stable. Each figure is the median
over `repeats` checks of random heuristic-feasible placements on that pile, one core. The same
checks run without the affected-set restriction, without early exit and with the full support
closure, side by side, so the gain of each is measured in the same run; a repeated check of one
placement shows what the scene cache saves (compiling is then skipped). Times are this process's CPU
time (one core, robust to other load on a shared machine). The slow variants (every
box free, full settle) take SLOW_REPEATS checks on the largest pile: a naive 40-box check costs
seconds (on the 20-box pile they take as many as the others, so the ratios there compare the same
placements).

The transport figures time the EUMOS 40509 acceleration test (`pallet_suite.physics.transport`) on
the largest pile: one pulse of 0.5 g in +x run to the end, the same pulse stopped once it fails
(`_verdict`), and the scene compiled and the pile rested beforehand, once per pile (`_setup`); then
the whole pass/fail test at 0.5 g in all four directions as eval and deploy run it once per pallet
(`transport_<n>_box_test_s`: setup included, stopping at the first failing direction), beside the
same test running every direction (`_every_direction`, the verdict's cost before it stopped early),
on the 20-box pile too (it passes, so every direction runs to the end).
"""
from __future__ import annotations

import os
import statistics
import time

import numpy as np

from pallet_suite.masks.geometric import HeuristicMask
from pallet_suite.pallet import PalletState
from pallet_suite.physics.oracle import SettleConfig, StabilityOracle, commit
from pallet_suite.physics.transport import AXES, TransportTest
from pallet_suite.scenario import Scenario, load_scenario

PILE_SIZES = (0, 10, 20, 30, 40)
TRANSPORT_REPEATS = 3  # pulses per transport figure: each is seconds, not milliseconds
SLOW_REPEATS = 5  # checks per largest-pile figure of the variants without the affected set or the early exit
SLOW_VARIANTS = ("_simulate_all", "_no_early_exit", "_naive")
TRANSPORT_K = 0.5


def random_stable_piles(scenario: Scenario, sizes: tuple[int, ...], seed: int) -> dict[int, PalletState]:
    """Snapshots of one seeded random stable play at each pile size it reaches.

    Boxes arrive in a seeded random order and lie in the lowest column
    (random among equals) of a grid of square columns as wide as the boxes' middle side; a hard box only goes on hard boxes, and every
    placement must pass the oracle (with placement noise). Pure random play stalls near 25 boxes,
    long before 40.
    """
    rng = np.random.default_rng(seed)
    oracle = StabilityOracle(scenario)
    state = PalletState(scenario)
    order = [scenario.boxes[i] for i in rng.permutation(len(scenario.boxes))]
    piles = {0: state.copy()} if 0 in sizes else {}
    side = min(sorted(state.extent(b, 0))[1] for b in scenario.box_types)  # column width, cells
    columns = [(x, y) for x in range(0, state.shape[0] - side + 1, side) for y in range(0, state.shape[1] - side + 1, side)]
    for box in order:
        fitting = [o for o in scenario.orientations if max(state.extent(box, o)[:2]) <= side] or list(scenario.orientations)
        orientation = max(fitting, key=lambda o: (state.extent(box, o)[0] * state.extent(box, o)[1], -state.extent(box, o)[2]))
        lx, ly, _ = state.extent(box, orientation)
        shuffled = [columns[i] for i in rng.permutation(len(columns))]
        for x, y in sorted(shuffled, key=lambda c: state.drop_z(c[0], c[1], (lx, ly, 0))):
            if not state.fits(box, orientation, x, y):
                continue
            candidate = state.candidate(box, orientation, x, y)
            below = [state.placed[j].box.rigidity for j in state.supporters(candidate)]
            if box.rigidity > min(below, default=box.rigidity):
                continue
            verdict = oracle.judge(state, candidate, rng)
            if verdict.stable:
                commit(state, candidate, verdict)
                break
        if len(state.placed) in sizes:
            piles[len(state.placed)] = state.copy()
        if len(state.placed) >= max(sizes):
            break
    return piles


def _check_ms(oracle: StabilityOracle, state: PalletState, rng: np.random.Generator, repeats: int,
              again: bool = False) -> float:
    """Median ms of one check of a random heuristic-feasible placement; with `again`, of a second check of
    the same placement (the oracle's scene cache holds its compiled scene: what a planner's repeats cost)."""
    mask, scenario = HeuristicMask(), state.scenario
    times = []
    while len(times) < repeats:
        box = scenario.box_types[rng.integers(len(scenario.box_types))]
        orientation = int(rng.choice(scenario.orientations))
        feasible = np.argwhere(mask.feasible(state, box, orientation))
        if not len(feasible):
            continue
        x, y = feasible[rng.integers(len(feasible))]
        candidate = state.candidate(box, orientation, int(x), int(y))
        if again:
            oracle.judge(state, candidate, rng)
        start = time.process_time()
        oracle.judge(state, candidate, rng)
        times.append(time.process_time() - start)
    return 1e3 * statistics.median(times)


def _transport_s(state: PalletState, repeats: int) -> dict[str, float]:
    """Seconds of the transport test on `state`: "" one 0.5 g pulse in +x to the end (the full report),
    "_verdict" the same pulse stopped once it fails (what the k-value bisection runs), "_setup" compiling
    its scene and resting the pile (once per pile); medians of `repeats`."""
    start = time.process_time()
    test = TransportTest(state)
    figures = {"_setup": time.process_time() - start}
    for suffix, early_exit in (("", False), ("_verdict", True)):
        times = []
        for _ in range(repeats):
            start = time.process_time()
            test.pulse(TRANSPORT_K, "+x", early_exit=early_exit)
            times.append(time.process_time() - start)
        figures[suffix] = statistics.median(times)
    return figures


def _transport_test_s(state: PalletState, repeats: int) -> dict[str, float]:
    """Seconds of the whole pass/fail test at TRANSPORT_K in all four directions, setup included: "_test" as
    eval runs it once per pallet (`TransportTest.run` with its early exit: setup, then the directions in turn
    up to the first that fails), "_test_every_direction" each direction run to its verdict; medians of
    `repeats`, and "_test_passed" (1 or 0) the verdict. One run gives both: the test's pulses are the first
    ones of the every-direction run, so its time is read when the first direction fails (or at the end)."""
    fast, every, passed = [], [], 0.0
    for _ in range(repeats):
        start, verdict_s = time.process_time(), None
        test = TransportTest(state)
        for direction in AXES["both"]:
            if not test.pulse(TRANSPORT_K, direction, early_exit=True).passed and verdict_s is None:
                verdict_s = time.process_time() - start
        every.append(time.process_time() - start)
        fast.append(every[-1] if verdict_s is None else verdict_s)
        passed = float(verdict_s is None)
    return {"_test": statistics.median(fast), "_test_every_direction": statistics.median(every),
            "_test_passed": passed}


def run(repeats: int | None = None, seed: int = 0) -> tuple[dict, dict]:
    repeats = repeats or 30
    load = os.getloadavg()[0]
    scenario = load_scenario(preset="paper")
    for pile_seed in range(seed, seed + 20):  # some arrival orders strand the last boxes
        piles = random_stable_piles(scenario, PILE_SIZES, pile_seed)
        if max(PILE_SIZES) in piles:
            break
    variants = {"": StabilityOracle(scenario),
                "_simulate_all": StabilityOracle(scenario, simulate_all=True),
                "_no_early_exit": StabilityOracle(scenario, SettleConfig(early_exit=False)),
                "_naive": StabilityOracle(scenario, SettleConfig(early_exit=False), simulate_all=True),
                "_support_rule": StabilityOracle(scenario, reach="support")}
    metrics: dict[str, float | None] = {}
    for size in PILE_SIZES:
        for suffix, oracle in variants.items():
            if suffix and size != 20 and size != max(piles):
                continue
            key = f"check_ms_median_{size}_boxes{suffix}"
            checks = min(repeats, SLOW_REPEATS) if suffix in SLOW_VARIANTS and size == max(piles) else repeats
            metrics[key] = (round(_check_ms(oracle, piles[size], np.random.default_rng(seed + size), checks), 3)
                            if size in piles else None)
    for size in (20, max(piles)):
        metrics[f"check_ms_median_{size}_boxes_cached_scene"] = round(
            _check_ms(StabilityOracle(scenario), piles[size], np.random.default_rng(seed + size), repeats, again=True), 3)
    for suffix, seconds in _transport_s(piles[max(piles)], TRANSPORT_REPEATS).items():
        metrics[f"transport_{max(piles)}_box{suffix}_s"] = round(seconds, 3)
    for size in (20, max(piles)):
        for suffix, value in _transport_test_s(piles[size], TRANSPORT_REPEATS).items():
            metrics[f"transport_{size}_box{suffix}" + ("" if suffix == "_test_passed" else "_s")] = round(value, 3)
    config = {"preset": "paper", "repeats": repeats, "seed": seed, "pile_seed": pile_seed, "cores": 1,
              "clock": "process CPU time", "load_average_1min_at_start": load,
              "largest_pile_reached": max(piles),
              "variants": "_simulate_all: every box free; _no_early_exit: full 1 s settle; _naive: both; "
                          "_support_rule: the full support closure (the affected set before the load rule); "
                          "_cached_scene: the same placement checked a second time (compiled scene reused); "
                          f"transport: one 0.5 g pulse in +x (_verdict: stopped once it fails; _setup: scene "
                          f"and rest, once per pile), median of {TRANSPORT_REPEATS}; transport_N_box_test: the "
                          f"pass/fail test at 0.5 g in +x, -x, +y, -y with setup, as eval runs it per pallet "
                          f"(stops at the first failing direction; _every_direction: all four run), median of "
                          f"{TRANSPORT_REPEATS}",
              "slow_variant_repeats": min(repeats, SLOW_REPEATS), "load_average_1min_at_end": os.getloadavg()[0]}
    return metrics, config
