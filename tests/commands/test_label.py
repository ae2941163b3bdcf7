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


def test_all_physics_simulates_what_the_statics_decide_and_agrees(tmp_path, paper):
    queries = mid_episode_queries(paper, 1, seed=12)
    source = tmp_path / "states.npz"
    write_shard(source, paper, [Record(i, q) for i, q in enumerate(queries)])
    runs = {}
    for flag in ([], ["--all-physics"]):
        out = tmp_path / ("all" if flag else "fast")
        result = CliRunner().invoke(main, ["label", str(source), str(out), *flag])
        assert result.exit_code == 0, result.output
        sims = int(result.output.split("maps (")[1].split(" simulations")[0])
        runs[bool(flag)] = sims, {r.index: r.label for r in read_records(out)[1]}
    (fast_sims, fast), (all_sims, full) = runs[False], runs[True]
    assert all_sims > fast_sims
    assert all(np.array_equal(fast[i], full[i]) for i in full)


def test_bad_input_exits_2(tmp_path):
    (tmp_path / "junk.npz").write_text("junk")
    result = CliRunner().invoke(main, ["label", str(tmp_path / "junk.npz"), str(tmp_path / "o")])
    assert result.exit_code == 2 and "not a readable label shard" in result.output
    assert CliRunner().invoke(main, ["label", str(tmp_path / "none"), str(tmp_path / "o")]).exit_code == 2


def test_one_labeller_per_folder_and_a_killed_ones_leftovers_are_cleaned(tmp_path, quick):
    import os
    import signal
    import subprocess
    import sys
    import time

    source = tmp_path / "states.npz"
    write_shard(source, quick, [Record(i, q) for i, q in enumerate(mid_episode_queries(quick, 3, seed=8))])
    out = tmp_path / "labels"
    first = subprocess.Popen([sys.executable, "-m", "pallet_suite.cli", "label", str(source), str(out),
                              "--draws", "500", "--shard-size", "1"],
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 60
        while not (out / ".lock").is_file() or (out / ".lock").read_text().strip() != str(first.pid):
            assert first.poll() is None and time.monotonic() < deadline
            time.sleep(0.05)
        second = CliRunner().invoke(main, ["label", str(source), str(out)])
        assert first.poll() is None, "the first labeller ended before the second one started"
    finally:
        first.send_signal(signal.SIGKILL)
        first.wait()
    lines = second.stderr.strip().splitlines()
    assert second.exit_code == 2 and len(lines) == 1, second.stderr
    assert f"{out} is being labelled by another process (pid {first.pid})" in lines[0]
    assert not list(out.glob("shard-*.npz"))  # the refused labeller wrote nothing

    left = out / f".tmp-{first.pid}-half.npz"  # what a kill in the middle of a shard write leaves
    left.write_bytes(b"half a shard")
    third = CliRunner().invoke(main, ["label", str(source), str(out)])
    assert third.exit_code == 0, third.output
    assert f"removed 1 temporary file(s) in {out} left by a killed writer: {left.name}" in third.stderr
    assert not left.exists() and sorted(r.index for r in read_records(out)[1]) == [0, 1, 2]
    assert (out / ".lock").read_text().strip() == str(os.getpid())  # the dead holder's lock was taken over
