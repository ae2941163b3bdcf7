"""`pallet bench labels`: seconds per 25 x 25 map on one core, simulations per map, 2-worker speed-up.

States come from mid-episode random play on the paper preset (see pallet_suite.labelling.states).
The labeller judges with the crush rule and static loads, decides by statics the cells where the
box must crush its supporters (`LabelConfig.crush_statics`) and the draws where it rests, centre well
inside, on supports that cannot move (`LabelConfig.stand_statics`); each random-play map is also
labelled by the reference, which simulates every cell the paper's shortcuts leave with the oracle's
load rule (every box it frees simulated), for the time and the share of the reference's simulated
cells whose labels agree, by the fast path without the stand shortcut and without either statics
shortcut, for what each part buys; so is the 40-box staggered map. Mid-episode random-play piles
leave the reach rules little to cut (scenes of a few boxes either way), so there the lead comes from
the statics shortcuts (a heavy box on soft ones; a box standing on hard ones); on staggered piles of
one soft box type, where every box rests on up to four below it, the reach rules make it several-fold. The 64-box staggered map is left out: it
took ~40-50 s alone, most of the bench, and the 40-box map already shows the reach rules' gain.
Each random-play map is also labelled transport-aware (the scenario with `transport: {k: 0.5}`: a
stable cell whose column fails the EUMOS 40509 test at 0.5 g is infeasible), against the gravity-only
fast map of the same run.
Serial figures are the labelling process's CPU seconds (one core; robust to other load on the
machine), with wall seconds beside them; the speed-up is wall time of a warm 1-worker pool over a
warm 2-worker pool and is only meaningful on an otherwise idle machine (the config records the load).
"""
from __future__ import annotations

import os
import time

import numpy as np

from pallet_suite.labelling.dataset import Record
from pallet_suite.labelling.farm import LabelFarm
from pallet_suite.labelling.labeller import LabelConfig, Labeller
from pallet_suite.labelling.states import mid_episode_queries
from pallet_suite.physics.oracle import StabilityOracle
from pallet_suite.physics.piles import staggered_pile
from pallet_suite.scenario import load_scenario

DEFAULT_MAPS = 4  # random-play maps, each labelled six ways and by two farms
PILE_SIZES = (10, 20, 40)
REFERENCE_PILE = 40
TRANSPORT_K = 0.5  # g: the usual road requirement
ALL_PHYSICS = LabelConfig(crush_statics=False, stand_statics=False)  # the reference: every cell past the paper's shortcuts simulated
NO_STAND = LabelConfig(stand_statics=False)  # the crush statics only, every standing draw simulated


def reference_labeller(scenario) -> Labeller:
    """The rule the fast labeller replaced: the oracle's load rule (every box it frees simulated) on every
    cell past the paper's two shortcuts."""
    return Labeller(StabilityOracle(scenario), ALL_PHYSICS)


def pile_size_seconds(scenario) -> dict[str, float]:
    """CPU seconds of one full physics map of a soft 6x6x4 box on staggered piles of that box, per pile size;
    on the REFERENCE_PILE-box pile also by the reference (the load rule, every box it frees simulated), where
    the reach rules have boxes to leave out."""
    box = next(b for b in scenario.box_types if b.size == (6, 6, 4))
    labellers = {"": Labeller.for_scenario(scenario), "_reference": reference_labeller(scenario)}
    seconds = {}
    for boxes in PILE_SIZES:
        state = staggered_pile(scenario, box, boxes)
        for suffix, labeller in labellers.items():
            if suffix and boxes != REFERENCE_PILE:
                continue
            start = time.process_time()
            labeller.label(state, box, 0)
            seconds[f"label_map{suffix}_s_staggered_{boxes}_boxes"] = time.process_time() - start
    seconds[f"label_map_reference_over_fast_staggered_{REFERENCE_PILE}_boxes"] = (
        seconds[f"label_map_reference_s_staggered_{REFERENCE_PILE}_boxes"]
        / seconds[f"label_map_s_staggered_{REFERENCE_PILE}_boxes"])
    return seconds


def _farm_seconds(scenario, records: list[Record], workers: int) -> float:
    """Wall time for a warm farm (workers started and primed) to label all `records`."""
    with LabelFarm(scenario, workers) as farm:
        farm.run(records[:workers])
        start = time.perf_counter()
        farm.run(records)
        return time.perf_counter() - start


def run(repeats: int | None, seed: int) -> tuple[dict, dict]:
    """Label `repeats` random-play maps serially (fast, plain, fast without the stand shortcut, fast without
    either statics shortcut, reference and transport-aware), then with 1 and 2 workers."""
    maps = repeats or DEFAULT_MAPS
    load = os.getloadavg()[0]
    scenario = load_scenario(preset="paper")
    queries = mid_episode_queries(scenario, maps, seed)
    labellers = {"fast": Labeller.for_scenario(scenario), "plain": Labeller.for_scenario(scenario, fast=False),
                 "no_stand": Labeller.for_scenario(scenario, NO_STAND),
                 "no_statics": Labeller.for_scenario(scenario, ALL_PHYSICS), "reference": reference_labeller(scenario),
                 "transport": Labeller.for_scenario(scenario.with_transport(TRANSPORT_K))}
    timings: dict[str, list[float]] = {name: [] for name in labellers}
    wall = []
    sims, agree, same_cells, simulated, by_statics, by_stand = [], 0, 0, 0, 0, 0
    tests, stable, unsafe = [], 0, 0
    for query in queries:
        results = {}
        for name, labeller in labellers.items():
            start, start_wall = time.process_time(), time.perf_counter()
            results[name] = labeller.label(query.state, query.box, query.orientation, query.seed)
            timings[name].append(time.process_time() - start)
            if name == "fast":
                wall.append(time.perf_counter() - start_wall)
        fast = results["fast"]
        sims.append(fast.sims)
        reference = results["reference"]
        agree += bool((fast.feasible == results["plain"].feasible).all())
        same_cells += int((fast.feasible == reference.feasible)[reference.simulated].sum())
        simulated += int(reference.simulated.sum())
        by_statics += int((reference.simulated & ~fast.simulated).sum())
        by_stand += int((reference.simulated & results["no_stand"].simulated & ~fast.simulated).sum())
        transport = results["transport"]
        tests.append(transport.transport_tests)
        stable += int(fast.feasible.sum())
        unsafe += int(transport.unsafe.sum())
    records = [Record(i, q) for i, q in enumerate(queries)]
    one, two = _farm_seconds(scenario, records, 1), _farm_seconds(scenario, records, 2)
    metrics = {
        "label_map_s_median": float(np.median(timings["fast"])),
        "label_map_wall_s_median": float(np.median(wall)),
        "label_map_plain_s_median": float(np.median(timings["plain"])),
        "label_map_reference_s_median": float(np.median(timings["reference"])),
        "label_map_no_stand_s_median": float(np.median(timings["no_stand"])),
        "label_map_no_statics_s_median": float(np.median(timings["no_statics"])),
        "label_map_reference_over_fast": float(np.median(timings["reference"]) / np.median(timings["fast"])),
        "simulated_cells_as_reference_fraction": same_cells / max(simulated, 1),
        "reference_cells_decided_by_statics_fraction": by_statics / max(simulated, 1),
        "reference_cells_decided_by_stand_statics_fraction": by_stand / max(simulated, 1),
        "label_map_transport_s_median": float(np.median(timings["transport"])),
        "label_map_transport_over_gravity": float(np.median(timings["transport"]) / np.median(timings["fast"])),
        "transport_tests_per_map_median": float(np.median(tests)),
        "transport_unsafe_fraction_of_stable": unsafe / max(stable, 1),
        "label_speedup_2_workers": one / two,
        "sims_per_map_median": float(np.median(sims)),
        "fast_equals_plain_fraction": agree / maps,
    }
    metrics.update(pile_size_seconds(scenario))
    config = {"preset": "paper", "maps": maps, "staggered": "6x6x4 soft boxes, layers one cell apart, same box labelled", "seed": seed, "boxes_on_pallet_median":
              float(np.median([len(q.state.placed) for q in queries])), "draws": 1, "rule": "all", "reach": "crush, static loads, crush and stand statics (reference: load, every cell simulated)",
              "transport_k": TRANSPORT_K,
              "transport": "column of the box and what carries it, both axes, stopped at the first failing direction",
              "serial": "one process, one core", "farm": "process pool, 1 vs 2 workers, warm", "cpus": os.cpu_count(),
              "load_average_1min_at_start": load,
              "load_average_1min_at_end": os.getloadavg()[0]}
    return metrics, config
