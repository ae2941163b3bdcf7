import numpy as np
from click.testing import CliRunner

from pallet_suite.cli import main
from pallet_suite.labelling.dataset import Record, read_records, write_shard
from pallet_suite.labelling.labeller import LabelConfig, Labeller
from pallet_suite.labelling.states import mid_episode_queries


def test_label_writes_labelled_shards_and_resumes(tmp_path, quick):
    queries = mid_episode_queries(quick, 3, seed=8)
    source = tmp_path / "states.npz"
    write_shard(source, quick, [Record(i, q) for i, q in enumerate(queries)])
    out = tmp_path / "labels"
    result = CliRunner().invoke(main, ["label", str(source), str(out), "--workers", "2", "--shard-size", "2"])
    assert result.exit_code == 0, result.output
    assert "labelled 3 maps" in result.output
    _, records = read_records(out)
    labeller = Labeller.for_scenario(quick)
    assert sorted(r.index for r in records) == [0, 1, 2]
    for record in records:
        q = queries[record.index]
        assert np.array_equal(record.label, labeller.label(q.state, q.box, q.orientation, q.seed).feasible)
    again = CliRunner().invoke(main, ["label", str(source), str(out)])
    assert again.exit_code == 0 and "labelled 0 maps" in again.output and "3 already" in again.output
    assert len(read_records(out)[1]) == 3


def test_label_draws_and_rule_reach_the_labeller(tmp_path, quick):
    q = mid_episode_queries(quick, 1, seed=9)[0]
    source = tmp_path / "one.npz"
    write_shard(source, quick, [Record(0, q)])
    result = CliRunner().invoke(main, ["label", str(source), str(tmp_path / "o"), "--draws", "3", "--rule", "majority"])
    assert result.exit_code == 0, result.output
    expected = Labeller.for_scenario(quick, LabelConfig(3, "majority")).label(q.state, q.box, q.orientation, q.seed)
    assert np.array_equal(read_records(tmp_path / "o")[1][0].label, expected.feasible)


def test_bad_input_exits_2(tmp_path):
    (tmp_path / "junk.npz").write_text("junk")
    result = CliRunner().invoke(main, ["label", str(tmp_path / "junk.npz"), str(tmp_path / "o")])
    assert result.exit_code == 2 and "not a readable label shard" in result.output
    assert CliRunner().invoke(main, ["label", str(tmp_path / "none"), str(tmp_path / "o")]).exit_code == 2
