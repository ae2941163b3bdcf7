"""The agent: the per-cell policy's masked categorical, the paper's categorical heads, MaskablePPO's per-head
masks, and checkpoints that hold tensors only."""
import numpy as np
from stable_baselines3.common.distributions import MultiCategoricalDistribution

from pallet_suite.train.agent import AgentConfig, build_agent, normalize
from pallet_suite.envs.palletize import marginal_action_mask
from pallet_suite.train.envs import EnvSpec, make_vec_env

SMALL = AgentConfig(n_steps=16, batch_size=16, n_epochs=1, pallet_dim=16, buffer_dim=8, hidden=16)


def test_ppo_uses_categorical_heads_and_learns_a_step(quick):
    venv = normalize(make_vec_env(EnvSpec(quick, mask="heuristic", policy="paper"), 1, seed=0), SMALL)
    model = build_agent(venv, SMALL, "project", seed=0, policy="paper")
    assert isinstance(model.policy.action_dist, MultiCategoricalDistribution)
    assert list(model.policy.action_dist.action_dims) == [quick.buffer_size, len(quick.orientations), 12, 12]
    before = [p.detach().clone() for p in model.policy.parameters()]
    model.learn(16)
    assert any(not np.allclose(a.numpy(), b.detach().numpy()) for a, b in zip(before, model.policy.parameters()))
    venv.close()


def test_marginal_mask_allows_exactly_the_used_values():
    maps = np.zeros((2, 3, 4, 5), dtype=bool)
    maps[1, 2, 3, 0] = True
    maps[1, 0, 1, 4] = True
    mask = marginal_action_mask(maps)
    assert mask.tolist() == [False, True] + [True, False, True] + [False, True, False, True] + \
        [True, False, False, False, True]
    assert marginal_action_mask(np.zeros((2, 3, 4, 5), dtype=bool)).all()


def test_maskable_ppo_only_samples_allowed_values(quick):
    venv = normalize(make_vec_env(EnvSpec(quick, mask="heuristic", policy="paper"), 1, seed=0), SMALL)
    model = build_agent(venv, SMALL, "logits", seed=0, policy="paper")
    obs = venv.reset()
    mask = np.zeros(2 + len(quick.orientations) + 24, dtype=bool)
    mask[[1, 2 + 3, 2 + 6 + 5, 2 + 6 + 12 + 7]] = True
    for _ in range(5):
        action, _ = model.predict(obs, deterministic=False, action_masks=mask[None])
        assert action[0].tolist() == [1, 3, 5, 7]
    env_masks = venv.env_method("action_masks")
    assert env_masks[0].shape == mask.shape and env_masks[0][:2].all()
    venv.close()


def test_per_cell_policy_gives_forbidden_cells_zero_probability_and_learns(quick):
    import torch

    venv = normalize(make_vec_env(EnvSpec(quick, mask="heuristic"), 1, seed=0), SMALL)
    model = build_agent(venv, SMALL, "project", seed=0, policy="cells")
    obs = venv.reset()
    tensors = {k: torch.as_tensor(v) for k, v in obs.items()}
    probs = torch.softmax(model.policy.logits(tensors), dim=1)[0]
    n, o, length, width = (int(v) for v in venv.action_space.nvec)
    allowed = torch.zeros(n * o, length, width)
    for k, row in enumerate(obs["rows"][0]):
        if row >= 0:
            allowed[int(row)] = torch.as_tensor(obs["allowed"][0, k])
    allowed = allowed.flatten() > 0.5
    assert allowed.any() and not allowed.all()
    probs = probs.detach()
    assert float(probs[~allowed].sum()) < 1e-12 and abs(float(probs[allowed].sum()) - 1) < 1e-5
    for _ in range(20):  # sampled actions are allowed ones, and their log-probabilities exact
        action, _, log_prob = model.policy(tensors)
        flat = model.policy.to_flat(action)
        assert allowed[flat[0]] and torch.isclose(log_prob[0], probs[flat[0]].log(), atol=1e-5)
    before = [p.detach().clone() for p in model.policy.parameters()]
    model.learn(16)
    assert any(not torch.equal(a, b) for a, b in zip(before, model.policy.parameters()))
    venv.close()


def test_saved_agent_restores_exactly_and_pickles_are_refused(quick, tmp_path):
    import pickle

    import pytest
    import torch

    from pallet_suite.errors import CheckpointError
    from pallet_suite.train.agent import restore_agent, save_agent

    venv = normalize(make_vec_env(EnvSpec(quick, mask="heuristic"), 1, seed=0), SMALL)
    model = build_agent(venv, SMALL, seed=0)
    model.learn(16)
    save_agent(model, venv, tmp_path)
    other = build_agent(venv, SMALL, seed=1)
    restore_agent(other, venv, tmp_path, timesteps=16)
    assert all(torch.equal(a, b) for a, b in zip(model.policy.state_dict().values(),
                                                 other.policy.state_dict().values()))
    assert other.num_timesteps == 16

    class Payload:
        def __reduce__(self):
            return (exec, ("open('/tmp/pallet_payload_ran', 'w').write('1')",))

    (tmp_path / "policy.pt").write_bytes(pickle.dumps({"weights": Payload()}))
    with pytest.raises(CheckpointError, match="not a weights file"):
        restore_agent(other, venv, tmp_path, timesteps=16)
    import os

    assert not os.path.exists("/tmp/pallet_payload_ran")
    venv.close()


def test_minibatches_without_the_second_copy_train_exactly_as_sb3s_buffer(quick):
    import torch
    from stable_baselines3.common.buffers import DictRolloutBuffer

    from pallet_suite.train.agent import MinibatchBuffer

    weights = []
    for buffer_class in (MinibatchBuffer, DictRolloutBuffer):
        venv = normalize(make_vec_env(EnvSpec(quick, mask="heuristic"), 1, seed=0), SMALL)
        model = build_agent(venv, SMALL, "project", seed=0, policy="cells")
        model.rollout_buffer_class = buffer_class
        model._setup_model()  # the buffer (and a fresh policy of the same seed) as SB3 would build it
        assert type(model.rollout_buffer) is buffer_class
        model.learn(32)
        weights.append([p.detach().clone() for p in model.policy.parameters()])
        venv.close()
    assert all(torch.equal(a, b) for a, b in zip(*weights))
