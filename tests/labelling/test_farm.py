import os
import signal

import numpy as np
import pytest

from pallet_suite.labelling.dataset import Record
from pallet_suite.labelling.farm import FarmError, LabelFarm
from pallet_suite.labelling.labeller import Labeller


@pytest.fixture(scope="module")
def serial(quick, quick_records):
    labeller = Labeller.for_scenario(quick)
    return {r.index: labeller.label(r.query.state, r.query.box, r.query.orientation, r.query.seed).feasible
            for r in quick_records}


def test_pool_of_two_gives_the_serial_labels(quick, quick_records, serial):
    with LabelFarm(quick, workers=2) as farm:
        results = farm.run(quick_records)
    assert [r.index for r in results] == [r.index for r in quick_records]
    for item in results:
        assert np.array_equal(item.label, serial[item.index])


def test_submit_returns_at_once_and_collect_yields_each_result_once(quick, quick_records, serial):
    with LabelFarm(quick, workers=1) as farm:
        farm.submit(quick_records[:2])
        farm.submit(quick_records[2:])
        assert farm.pending == {r.index for r in quick_records}
        with pytest.raises(FarmError, match="distinct"):
            farm.submit(quick_records[:1])  # still out: submitting it again would label it twice
        results = list(farm.collect())
        assert not farm.pending and not list(farm.collect())
    assert sorted(item.index for item in results) == sorted(serial)
    for item in results:
        assert np.array_equal(item.label, serial[item.index]) and item.labelled is None


def test_killed_worker_is_retried_without_lost_or_duplicate_labels(quick, quick_records, serial):
    seen, killed = [], []

    def kill_a_worker(item):
        seen.append(item.index)
        if not killed:  # one of the farm's own workers (other tests may leave children of this process)
            victim = next(iter(farm._pool._processes.values()))
            os.kill(victim.pid, signal.SIGKILL)
            killed.append(victim.pid)

    # each query four times under its own index, so that jobs are still out when the first result
    # comes back and the kill breaks the pool (with four records all could be done by then)
    records = [Record(100 + i, r.query) for i, r in enumerate(quick_records * 4)]
    original = {100 + i: r.index for i, r in enumerate(quick_records * 4)}
    with LabelFarm(quick, workers=2) as farm:
        results = farm.run(records, on_result=kill_a_worker)
        assert farm.restarts >= 1
    assert sorted(seen) == sorted(r.index for r in records)  # every label once, none twice
    for item in results:
        assert np.array_equal(item.label, serial[original[item.index]])


def test_farm_rejects_bad_setup(quick, quick_records):
    with pytest.raises(FarmError):
        LabelFarm(quick, backend="spark")
    with pytest.raises(FarmError):
        LabelFarm(quick, workers=0)
    with pytest.raises(FarmError, match="distinct"):
        LabelFarm(quick).run([quick_records[0], quick_records[0]])


def test_ray_backend_gives_the_pool_labels(quick, quick_records, serial):
    ray = pytest.importorskip("ray")
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        with LabelFarm(quick, workers=2, backend="ray") as farm:
            results = farm.run(quick_records)
    finally:
        ray.shutdown()
    for item in results:
        assert np.array_equal(item.label, serial[item.index])
