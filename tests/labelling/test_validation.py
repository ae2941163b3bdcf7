"""The label audit (`pallet_suite.labelling.validation`): every shortcut the labeller takes is sampled and
simulated, the stand rule's at the very draw it decided."""
from pallet_suite.labelling.states import iter_mid_episode_queries
from pallet_suite.labelling.validation import shortcut_disagreement
from pallet_suite.physics.oracle import StabilityOracle


def test_the_audit_samples_every_shortcut_and_the_stand_and_crush_rules_hold(paper):
    oracle = StabilityOracle(paper)
    queries = list(iter_mid_episode_queries(paper, 4, 11, oracle))
    result = shortcut_disagreement(queries, oracle, cells_per_map=5, seed=11)
    assert set(result) == {"floor", "low_support", "crushed", "stands"}
    assert result["stands"].sampled > 0 and result["crushed"].sampled > 0
    assert result["stands"].disagree == 0 and result["crushed"].disagree == 0 and result["floor"].disagree == 0
