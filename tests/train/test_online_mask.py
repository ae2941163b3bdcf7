"""Online mask learning: observation decoding, batched main-process inference, recording, labelled updates."""
import numpy as np
import pytest
import torch
from stable_baselines3.common.vec_env import DummyVecEnv

from pallet_suite.errors import PalletError
from pallet_suite.labelling.labeller import Labeller
from pallet_suite.masks.learned import make_learned_mask
from pallet_suite.train.envs import EnvSpec
from pallet_suite.train.observation import ObservationCodec
from pallet_suite.train.online_mask import MaskVecEnv, OnlineMask, OnlineMaskConfig


def _played_env(scenario, steps=3, seed=1):
    env = EnvSpec(scenario, mask="heuristic").factory(0, seed)()
    env.reset(seed=seed)
    env.action_space.seed(seed)
    for _ in range(steps):
        _, _, done, truncated, _ = env.step(env.action_space.sample())
        if done or truncated:
            env.reset()
    return env.unwrapped


def test_codec_rebuilds_voxels_heightmap_and_buffer(quick):
    env = _played_env(quick, steps=4)
    codec = ObservationCodec(quick)
    obs = env._observation()
    state = codec.state(obs["pallet"])
    np.testing.assert_allclose(state.voxels, env.state.voxels, rtol=1e-6)
    np.testing.assert_array_equal(state.heightmap, env.state.heightmap)
    assert codec.buffer(obs["buffer"]) == list(env.sequence.buffer)
    encoded = codec.encode(env.state, env.sequence.buffer)
    np.testing.assert_allclose(encoded["pallet"], obs["pallet"])
    np.testing.assert_allclose(encoded["buffer"], obs["buffer"])


def test_main_process_maps_equal_the_mask_on_the_real_state(quick):
    spec = EnvSpec(quick, mask="online", record_probability=1.0, policy="paper")
    venv = DummyVecEnv([spec.factory(rank, 3) for rank in range(3)])
    provider = make_learned_mask(quick, seed=5)
    wrapped = MaskVecEnv(venv, provider, quick)
    wrapped.reset()
    rng = np.random.default_rng(0)
    recorded = 0
    for _ in range(6):
        actions = np.stack([venv.action_space.sample() for _ in range(3)])
        actions[:, 0] = rng.integers(0, quick.buffer_size, 3)
        states = [(e.unwrapped.state.copy(), e.unwrapped.sequence.buffer) for e in venv.envs]
        wrapped.step_async(actions)
        _, _, _, infos = wrapped.step_wait()
        for (state, buffer), action, env in zip(states, actions, venv.envs):
            box = buffer[action[0]]
            expected = (provider.feasible(state, box, quick.orientations[action[1]]) if box is not None
                        else np.zeros(quick.grid_shape[:2], bool))
            np.testing.assert_array_equal(env.unwrapped.mask.next, expected)
        for info, (state, buffer), action in zip(infos, states, actions):
            if buffer[action[0]] is not None:
                query = info["mask_query"]
                recorded += 1
                assert query.box == buffer[action[0]]
                assert query.cell == tuple(info["used_cell"] or info["chosen_cell"])  # sparse labels centre here
                assert query.failed == (info["end_reason"] in ("unstable", "infeasible"))
                np.testing.assert_array_equal(query.state.voxels, state.voxels)
    assert recorded > 0


@pytest.mark.parametrize("train_records", [2, 3, 9, 40, 800, 12_000])
def test_schedule_spends_the_sample_budget(train_records):
    config = OnlineMaskConfig(samples_per_update=384, batch_size=32, max_passes=12)
    epochs, batch_size, per_epoch = config.schedule_for(train_records)
    budget = min(384, 12 * train_records)
    assert 1 <= batch_size <= max(1, train_records // 2) and per_epoch >= 2
    assert epochs * per_epoch * batch_size >= budget > (epochs - 1) * per_epoch * batch_size
    if train_records >= 2 * 384:
        assert (epochs, batch_size, per_epoch) == (1, 32, 12)  # one partial pass: cost independent of size


def test_settings_from_before_the_sample_budget_migrate():
    old = {"epochs": 3, "max_batches": 16, "batch_size": 32, "lr": 0.003, "label_workers": 1,
           "capacity": 16000, "min_batches": 24}
    config = OnlineMaskConfig(**OnlineMaskConfig.migrate(old))
    assert config.samples_per_update == 3 * 16 * 32 and config.val_records == 16000 and config.label_workers == 1
    assert OnlineMaskConfig.migrate({"samples_per_update": 7}) == {"net": "unet3d", "labels": "full",
                                                                  "samples_per_update": 7}
    assert OnlineMaskConfig.migrate({"net": "cells"}) == {"net": "cells", "labels": "full"}
    assert OnlineMaskConfig.migrate({"net": "cells", "labels": "sparse"}) == {"net": "cells", "labels": "sparse"}


def test_bad_config_is_refused():
    with pytest.raises(PalletError, match="samples_per_update"):
        OnlineMaskConfig(samples_per_update=0)
    with pytest.raises(PalletError, match="labels"):
        OnlineMaskConfig(labels="some")
    with pytest.raises(PalletError, match="backend"):
        OnlineMaskConfig(label_backend="spark")


def test_update_labels_with_physics_trains_and_round_trips(quick, tmp_path):
    env = _played_env(quick, steps=2)
    from pallet_suite.labelling.states import mid_episode_queries

    queries = mid_episode_queries(quick, 12, seed=2)
    config = OnlineMaskConfig(samples_per_update=16, batch_size=8, label_workers=1, labels="full")
    online = OnlineMask(quick, config, seed=0)
    before = [p.detach().clone() for p in online.model.parameters()]
    try:
        sent = online.update(queries)  # labels overlap the next rollout: they arrive one update later
        assert (sent.labelled, sent.submitted, sent.dataset, len(online.pending)) == (0, 12, 0, 12)
        metrics = online.update([])
        records = online.dataset.records()
        labeller = Labeller.for_scenario(quick)
        for record, query in zip(records[:3], queries[:3]):
            np.testing.assert_array_equal(record.label, labeller.label(query.state, query.box, query.orientation,
                                                                       query.seed).feasible)
    finally:
        online.close()
    assert metrics.labelled == 12 and metrics.dataset == 12
    assert np.isnan(metrics.iou) or 0.0 <= metrics.iou <= 1.0  # NaN: the validation maps allow no cell
    assert any(not torch.equal(a, b) for a, b in zip(before, online.model.parameters()))
    online.save(tmp_path)
    again = OnlineMask(quick, online.config, seed=9)
    again.load(tmp_path)
    assert len(again.dataset) == 12 and again.updates == 2
    for a, b in zip(online.model.state_dict().values(), again.model.state_dict().values()):
        assert torch.equal(a, b)
    assert env.state is not None


def test_cell_mask_env_narrows_allowed_to_the_mask_on_the_real_state(quick):
    """The per-cell path: the main process's verdict on the env's channels equals the mask on the real state."""
    from pallet_suite.train.cell_obs import option_rows
    from pallet_suite.train.online_mask import CellMaskVecEnv

    spec = EnvSpec(quick, mask="online", record_probability=1.0)
    venv = DummyVecEnv([spec.factory(rank, 3) for rank in range(2)])
    provider = make_learned_mask(quick, seed=5)
    wrapped = CellMaskVecEnv(venv, provider, quick)
    obs = wrapped.reset()
    for _ in range(4):
        for i, env in enumerate(venv.envs):
            state, buffer = env.unwrapped.state, env.unwrapped.sequence.buffer
            for k, (row, slot, index, box) in enumerate(option_rows(quick, buffer)):
                assert obs["rows"][i, k] == row
                expected = provider.feasible(state, box, quick.orientations[index])
                np.testing.assert_array_equal(obs["allowed"][i, k] > 0.5, expected)
        actions = []
        for i in range(2):  # an allowed action of each env, or any when nothing is allowed
            ks, xs, ys = np.nonzero(obs["allowed"][i])
            row = int(obs["rows"][i, ks[0]]) if len(ks) else 0
            cell = (int(xs[0]), int(ys[0])) if len(ks) else (0, 0)
            actions.append([row // len(quick.orientations), row % len(quick.orientations), *cell])
        wrapped.step_async(np.array(actions))
        obs, _, _, infos = wrapped.step_wait()
        for env, info, action in zip(venv.envs, infos, actions):
            if info.get("used_cell") is not None:
                assert tuple(info["used_cell"]) == tuple(action[2:])  # the env did not move the cell


_KILLED_TRAINER = """
import os, signal, sys
from pallet_suite.labelling.states import mid_episode_queries
from pallet_suite.scenario import load_scenario
from pallet_suite.train.online_mask import OnlineMask, OnlineMaskConfig

quick = load_scenario(preset="quick")
queries = mid_episode_queries(quick, 10, seed=4)
online = OnlineMask(quick, OnlineMaskConfig(samples_per_update=8, batch_size=4, label_workers=1), seed=0)
online.update(queries[:4])           # ids 0-3 out
online.update(queries[4:])           # 0-3 in the dataset, 4-9 out
online.save(sys.argv[1])             # the checkpoint, with the jobs still out
os.kill(os.getpid(), signal.SIGKILL)  # killed while the farm labels 4-9
"""


def test_kill_during_labelling_then_resume_loses_and_repeats_nothing(quick, tmp_path):
    import subprocess
    import sys

    from pallet_suite.labelling.states import mid_episode_queries
    from pallet_suite.train.mask_dataset import is_validation

    folder = tmp_path / "checkpoint"
    folder.mkdir()
    done = subprocess.run([sys.executable, "-c", _KILLED_TRAINER, str(folder)], timeout=240)
    assert done.returncode == -9 and (folder / "pending.npz").is_file()
    queries = mid_episode_queries(quick, 10, seed=4)
    resumed = OnlineMask(quick, OnlineMaskConfig(samples_per_update=8, batch_size=4, label_workers=1), seed=0)
    try:
        resumed.load(folder)
        assert [r.index for r in resumed.dataset.records()] == list(range(4))
        assert [r.index for r in resumed.pending] == list(range(4, 10))  # resubmitted at load
        metrics = resumed.update(queries[:2])  # a new rollout's queries get the next ids
        assert metrics.labelled == 6 and metrics.submitted == 2
    finally:
        resumed.close()
    records = resumed.dataset.records()
    assert [r.index for r in records] == list(range(10)) and [r.index for r in resumed.pending] == [10, 11]
    labeller = Labeller.for_scenario(quick)
    for record, query in zip(records, queries):
        assert record.query.seed == query.seed  # each query once, in recording order
        assert record.full or not is_validation(record.index)  # validation maps are always full
    for record, query in zip(records[4:7], queries[4:7]):  # labelled after the resume
        cells = None if record.full else record.labelled
        expected = labeller.label(query.state, query.box, query.orientation, query.seed, cells=cells).feasible
        assert np.array_equal(record.label, expected)


def test_observer_batches_the_cell_mask_like_the_provider(quick):
    """A planner's observation with the learned mask equals the provider's map, option by option."""
    from pallet_suite.train.cell_obs import CellObserver, option_rows

    env = _played_env(quick, steps=3)
    provider = make_learned_mask(quick, seed=7)
    obs = CellObserver(quick, provider).observe(env.state, env.sequence.buffer)
    for k, (row, _, index, box) in enumerate(option_rows(quick, env.sequence.buffer)):
        expected = provider.feasible(env.state, box, quick.orientations[index])
        np.testing.assert_array_equal(obs["allowed"][k] > 0.5, expected)
