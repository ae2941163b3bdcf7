"""The agent: categorical heads over the MultiDiscrete action, MaskablePPO honouring per-head masks."""
import numpy as np
from stable_baselines3.common.distributions import MultiCategoricalDistribution

from train.agent import AgentConfig, build_agent, normalize
from train.envs import EnvSpec, make_vec_env, marginal_action_mask

SMALL = AgentConfig(n_steps=16, batch_size=16, n_epochs=1, pallet_dim=16, buffer_dim=8, hidden=16)


def test_ppo_uses_categorical_heads_and_learns_a_step(quick):
    venv = normalize(make_vec_env(EnvSpec(quick, mask="heuristic"), 1, seed=0), SMALL)
    model = build_agent(venv, SMALL, "project", seed=0)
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
    venv = normalize(make_vec_env(EnvSpec(quick, mask="heuristic"), 1, seed=0), SMALL)
    model = build_agent(venv, SMALL, "logits", seed=0)
    obs = venv.reset()
    mask = np.zeros(2 + len(quick.orientations) + 24, dtype=bool)
    mask[[1, 2 + 3, 2 + 6 + 5, 2 + 6 + 12 + 7]] = True
    for _ in range(5):
        action, _ = model.predict(obs, deterministic=False, action_masks=mask[None])
        assert action[0].tolist() == [1, 3, 5, 7]
    env_masks = venv.env_method("action_masks")
    assert env_masks[0].shape == mask.shape and env_masks[0][:2].all()
    venv.close()
