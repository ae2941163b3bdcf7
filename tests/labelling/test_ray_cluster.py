"""Labelling on a Ray cluster started as a user would (`ray start --head`), joined by address.

One cluster (2 CPUs, this machine) serves both tests and is stopped afterwards. The commands run
in fresh processes, as a user's would: the cluster has token authentication on (Ray's default),
which a process joining by address must be told with RAY_AUTH_MODE=token before Ray loads.
"""
import importlib.util
import json
import os
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from pallet_suite.labelling.dataset import read_records, write_shard
from pallet_suite.labelling.labeller import Labeller
from pallet_suite.train.mask_dataset import MaskDataset

BIN = Path(sys.executable).parent
pytestmark = pytest.mark.skipif(importlib.util.find_spec("ray") is None or not (BIN / "ray").exists(),
                                reason="needs Ray (extra [ray])")

_ONLINE = """
import json, sys
import ray
from pallet_suite.labelling.dataset import read_records
from pallet_suite.train.online_mask import OnlineMask, OnlineMaskConfig

scenario, records = read_records(sys.argv[1])
online = OnlineMask(scenario, OnlineMaskConfig(label_workers=1, label_backend="ray", labels="full",
                                               samples_per_update=8, batch_size=4), seed=0)
online.update([r.query for r in records])
cpus = ray.cluster_resources()["CPU"]   # the cluster's: a private instance would have label_workers
metrics = online.update([])
online.save(sys.argv[2])
online.close()
print(json.dumps({"cpus": cpus, "labelled": metrics.labelled, "connected": ray.is_initialized()}))
"""


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def cluster():
    """(address, environment for its drivers) of a running 2-CPU head node; `ray stop` at the end."""
    env = {**os.environ, "RAY_AUTH_MODE": "token"}
    port = _free_port()
    try:  # a start that fails or times out may leave processes behind: stop them too
        started = subprocess.run([str(BIN / "ray"), "start", "--head", f"--port={port}", "--num-cpus=2",
                                  "--include-dashboard=false", "--disable-usage-stats"],
                                 env=env, capture_output=True, text=True, timeout=300)
        assert started.returncode == 0, started.stderr[-2000:]
        yield f"127.0.0.1:{port}", env
    finally:
        subprocess.run([str(BIN / "ray"), "stop"], env=env, capture_output=True, timeout=120)


def _serial(scenario, queries):
    labeller = Labeller.for_scenario(scenario)
    return [labeller.label(q.state, q.box, q.orientation, q.seed).feasible for q in queries]


def test_pallet_label_joins_the_cluster_by_address(cluster, quick, quick_records, tmp_path):
    address, env = cluster
    write_shard(tmp_path / "states.npz", quick, quick_records)
    done = subprocess.run([str(BIN / "pallet"), "label", str(tmp_path / "states.npz"), str(tmp_path / "out"),
                           "--workers", "2", "--label-backend", "ray", "--ray-address", address],
                          env=env, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    _, records = read_records(tmp_path / "out")
    assert [r.index for r in records] == [r.index for r in quick_records]
    for record, label in zip(records, _serial(quick, [r.query for r in quick_records])):
        assert np.array_equal(record.label, label)


def test_online_mask_labels_on_the_cluster_from_ray_address(cluster, quick, quick_records, tmp_path):
    address, env = cluster
    write_shard(tmp_path / "states.npz", quick, quick_records)
    done = subprocess.run([sys.executable, "-c", _ONLINE, str(tmp_path / "states.npz"), str(tmp_path)],
                          env={**env, "RAY_ADDRESS": address},  # Ray's own variable: no address in the config
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    result = json.loads(done.stdout.strip().splitlines()[-1])
    assert result == {"cpus": 2.0, "labelled": len(quick_records), "connected": False}
    dataset = MaskDataset.load(tmp_path / "dataset.npz", quick)
    for record, label in zip(dataset.records(), _serial(quick, [r.query for r in quick_records])):
        assert np.array_equal(record.label, label)
