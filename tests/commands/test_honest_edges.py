"""Honest edges (issue 23): every class of hostile or mistaken input is refused at the door.

One row per input, grouped by class: a typo, an empty name, an absurd value, a bomb (aliases,
nesting, endless digits), an oversize file, a damaged checkpoint or run-folder file, an
unreachable address, a contradictory calibration. Each must end with exit code 2, exactly one
line on stderr, and nothing written: every file under the row's folder is as it was before
(same names, sizes and modification times), and no output the command was asked for exists.
"""
from __future__ import annotations

import json
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import pytest
import torch
from click.testing import CliRunner

from pallet_suite.cli import main
from pallet_suite.resources import asset
from pallet_suite.schema import MAX_FILE_BYTES
from tests.commands.test_malformed_inputs import (BOX, PLACEMENT, QUICK, label_shard, mask_checkpoint, plan,
                                                  resumable_run, scenario_plan, write)

CELL = asset("calibration") / "cell.yaml"
BOMB = "a: &a [x, x, x, x, x, x, x, x, x]\nb: &b [*a, *a, *a, *a, *a, *a, *a, *a, *a]\n" + "".join(
    f"{chr(99 + i)}: &{chr(99 + i)} [{', '.join([f'*{chr(98 + i)}'] * 9)}]\n" for i in range(7))
HARDWARE = ["deploy", "--target", "hardware", "--dry-run", "--planner", "dbl"]


@dataclass(frozen=True)
class Row:
    """A refused input of class `kind`: `argv(folder)` writes it under `folder` and returns the arguments;
    `outputs` are paths (relative to the folder) the command was asked to write, which must not appear;
    `env` are environment variables the command runs with."""

    kind: str
    name: str
    argv: Callable[[Path], list[str]]
    outputs: tuple[str, ...] = ()
    env: tuple[tuple[str, str], ...] = ()


def quick_text(old: str, new: str) -> str:
    """The quick scenario's YAML with `old` replaced by `new` (which must be there)."""
    text = QUICK.read_text()
    assert old in text, old
    return text.replace(old, new)


def quick_plan(folder: Path, old: str, new: str) -> str:
    return scenario_plan(folder, quick_text(old, new))


def calibration(folder: Path, old: str, new: str) -> list[str]:
    """The hardware dry run on the bundled calibration with `old` replaced by `new`."""
    text = CELL.read_text()
    assert old in text, old
    return [*HARDWARE, "--calibration", write(folder, "cal.yaml", text.replace(old, new))]


def node_eds(folder: Path, content: bytes, node: str = "drive") -> list[str]:
    """The hardware dry run with every drive's (or the suction node's) EDS replaced by a file of `content`."""
    eds = write(folder, "node.eds", content)
    if node == "drive":
        return [*calibration(folder, "eds: null                    # EDS", f"eds: {eds}  # EDS"), "--camera", "synthetic"]
    return [*calibration(folder, "gripper: {node_id: 16, eds: null}", f"gripper: {{node_id: 16, eds: {eds}}}"),
            "--camera", "synthetic"]


def demo_model(folder: Path, model: str) -> list[str]:
    """`pallet replay` of a robosuite-layout demo file whose one demo's model_file is `model`."""
    import h5py
    import numpy as np

    path = folder / "demo.hdf5"
    with h5py.File(path, "w") as f:
        data = f.create_group("data")
        data.attrs.update(env="Palletize", env_info=json.dumps({"robots": "UR5e", "preset": "quick"}))
        demo = data.create_group("demo_1")
        demo.attrs["model_file"] = model
        demo.create_dataset("states", data=np.zeros((2, 3)))
        demo.create_dataset("actions", data=np.zeros((1, 7)))
    return ["replay", str(path)]


def deep_shard(folder: Path) -> list[str]:
    """`pallet label` of a shard whose stored scenario is JSON nested 20,000 deep."""
    import numpy as np

    shard = Path(label_shard(folder, "none")) / "shard-00000.npz"
    with np.load(shard) as stored:
        arrays = {k: stored[k] for k in stored.files}
    arrays["scenario"] = np.array("[" * 20000 + "]" * 20000)
    np.savez(shard, **arrays)
    return ["label", str(shard), str(folder / "out")]


def deep_demonstrations(folder: Path) -> list[str]:
    """`pallet train` warm-started from a demonstrations file whose meta is JSON nested 20,000 deep."""
    import numpy as np

    path = folder / "demos.npz"
    np.savez(path, cells=np.zeros(1), rows=np.zeros(1), allowed=np.zeros(1), actions=np.zeros(1),
             meta=np.array("[" * 20000 + "]" * 20000))
    return ["train", "--preset", "quick", "--steps", "8", "--envs", "1", "--warm-start", "greedy",
            "--demonstrations", str(path), "--out", str(folder / "run")]


def box_plan(folder: Path, **box) -> str:
    return plan(folder, placements=[{**PLACEMENT, "box": {**BOX, **box}}])


def planner_copy(folder: Path, damage: Callable[[Path], None]) -> list[str]:
    """`pallet eval` of a copy of the bundled `real` planner with `damage` done to the copy."""
    copy = folder / "planner"
    shutil.copytree(asset("checkpoints") / "real", copy)
    damage(copy)
    return ["eval", "--checkpoint", str(copy), "--preset", "real", "--episodes", "1"]


def run_with(folder: Path, files: dict[str, object]) -> list[str]:
    """`pallet train --resume` of a quick run whose latest checkpoint (or run folder, for the CSV logs) holds
    `files` (text, bytes, or JSON), besides a sane state.json."""
    run = Path(resumable_run(folder))
    write(run, "latest.json", {"checkpoint": "ckpt-0000000008", "timesteps": 8})
    checkpoint = {"state.json": {"timesteps": 8, "episodes": 1, "updates": 1}}
    for name, content in {**checkpoint, **files}.items():
        write(run if name.endswith(".csv") else run / "ckpt-0000000008", name, content)
    return ["train", "--out", str(run), "--resume", "--steps", "16"]


def run_config_with(folder: Path, **changes) -> list[str]:
    """`pallet train --resume` of a quick run whose config.json also holds `changes`."""
    run = Path(resumable_run(folder))
    write(run, "config.json", {**json.loads((run / "config.json").read_text()), **changes})
    return ["train", "--out", str(run), "--resume", "--steps", "16"]


def linked_run(folder: Path, name: str) -> list[str]:
    """`pallet train --resume` of a quick run whose entry `name` is a symbolic link to folder/outside/
    (for tb/) or to a file in it: the writer must refuse it, not follow it out of the run."""
    run = Path(resumable_run(folder))
    outside = folder / "outside"
    write(outside, "keep.csv", "timesteps\n")
    (run / name).symlink_to(outside if name == "tb" else outside / "keep.csv")
    return ["train", "--out", str(run), "--resume", "--steps", "8"]


def label_folder(folder: Path, shards: int = 0, link: str | None = None) -> list[str]:
    """`pallet label` of two quick states into folder/out, which already holds `shards` copies of those
    states (as shard-00000.npz, ...) and, with `link`, an entry of that name linked to the states file."""
    from pallet_suite.labelling.dataset import Record, write_shard
    from pallet_suite.labelling.states import mid_episode_queries
    from pallet_suite.scenario import load_scenario

    quick = load_scenario(preset="quick")
    states = write_shard(folder / "states.npz", quick, [Record(i, q) for i, q in
                                                         enumerate(mid_episode_queries(quick, 2, seed=1))])
    out = folder / "out"
    out.mkdir()
    for number in range(shards):
        shutil.copy(states, out / f"shard-{number:05d}.npz")
    if link is not None:
        (out / link).symlink_to(states)
    return ["label", str(states), str(out)]


def truncated_mask(folder: Path) -> str:
    """A quick mask checkpoint whose mask.pt is cut after 500 bytes."""
    checkpoint = Path(mask_checkpoint(folder))
    (checkpoint / "mask.pt").write_bytes((checkpoint / "mask.pt").read_bytes()[:500])
    return str(checkpoint)


def nan_weights(copy: Path) -> None:
    state = torch.load(copy / "policy.pt", weights_only=True)
    torch.save({key: torch.full_like(value, float("nan")) if value.is_floating_point() else value
                for key, value in state.items()}, copy / "policy.pt")


def flip_bytes(path: Path, count: int = 200) -> None:
    data = bytearray(path.read_bytes())
    middle = len(data) // 2
    data[middle:middle + count] = bytes(b ^ 0xFF for b in data[middle:middle + count])
    path.write_bytes(bytes(data))


def masked(folder: Path, checkpoint: str) -> list[str]:
    return ["mask", plan(folder), "--box", json.dumps(BOX), "--method", "learned", "--checkpoint", checkpoint]


PAD = "#" * (MAX_FILE_BYTES + 1)
ROWS = [
    # ---- typo: an unknown or misspelled key is an error, never silently ignored ----------------------
    Row("typo", "scenario phyics", lambda d: ["simulate", quick_plan(d, "physics:", "phyics:")]),
    Row("typo", "scenario execution_nosie", lambda d: ["simulate", scenario_plan(
        d, QUICK.read_text() + "execution_nosie: {xy_std: 0.1}\n")]),
    Row("typo", "scenario resolutoin", lambda d: ["simulate", quick_plan(d, "resolution: 1", "resolutoin: 1")]),
    Row("typo", "plan orientaton", lambda d: ["simulate", plan(d, placements=[
        {"box": BOX, "cell": [0, 0], "orientaton": 4}])]),
    Row("typo", "plan box densty", lambda d: ["simulate", plan(d, placements=[
        {**PLACEMENT, "box": {**BOX, "densty": 500}}])]),
    Row("typo", "mask --box key", lambda d: ["mask", plan(d), "--box", json.dumps({**BOX, "colour": "red"})]),
    Row("typo", "calibration tool_ofset", lambda d: calibration(d, "tool_offset:", "tool_ofset:")),
    Row("typo", "tag registry tag_sise_m", lambda d: [*HARDWARE, "--tags", write(
        d, "tags.yaml", (asset("tags") / "registry.yaml").read_text().replace("tag_size_m", "tag_sise_m"))]),
    Row("typo", "mask.json treshold", lambda d: masked(d, mask_checkpoint(d, treshold=0.5))),
    Row("typo", "run config sedd", lambda d: run_config_with(d, sedd=3)),
    # ---- empty: an empty name is an error, never the default -----------------------------------------
    Row("empty", "states --preset ''", lambda d: ["states", str(d / "s.npz"), "--preset", ""], ("s.npz",)),
    Row("empty", "eval --preset ''", lambda d: ["eval", "--planner", "greedy", "--preset", "", "--episodes", "1"]),
    Row("empty", "label-audit --preset ''", lambda d: ["label-audit", "--preset", "", "--states", "1"]),
    Row("empty", "scenario name ''", lambda d: ["simulate", quick_plan(d, "name: quick", "name: ''")]),
    Row("empty", "plan preset ''", lambda d: ["simulate", plan(d, preset="")]),
    Row("empty", "calibration robot.model ''", lambda d: calibration(d, "model: ur5e", "model: ''")),
    # ---- absurd value: finite but not physical ----------------------------------------------------------
    Row("absurd", "density 1e-300", lambda d: ["simulate", quick_plan(d, "density: 500", "density: 1.0e-300")]),
    Row("absurd", "rigidity 1e300", lambda d: ["simulate", quick_plan(d, "rigidity: 3", "rigidity: 1.0e+300")]),
    Row("absurd", "plan density 5e6", lambda d: ["simulate", box_plan(d, density=5e6)]),
    Row("absurd", "mask query box 100 long", lambda d: ["mask", plan(d), "--box", json.dumps(
        {**BOX, "size": [100, 6, 2]})], ("m.png",)),
    Row("absurd", "mask-train --lr inf", lambda d: ["mask-train", label_shard(d, "none"), "--out", str(d / "m"),
                                                    "--lr", "inf"], ("m",)),
    Row("absurd", "mask-train --dice-weight nan", lambda d: ["mask-train", label_shard(d, "none"), "--out",
                                                             str(d / "m"), "--dice-weight", "nan"], ("m",)),
    Row("absurd", "camera width 1e6", lambda d: calibration(d, "width: 640", "width: 1000000")),
    Row("absurd", "camera width 0.5", lambda d: calibration(d, "width: 640", "width: 0.5")),
    Row("absurd", "distortion k1 1e6", lambda d: calibration(d, "distortion: [0.0,", "distortion: [1.0e+6,")),
    Row("absurd", "tool offset 5 m", lambda d: calibration(d, "tool_offset: 0.08", "tool_offset: 5")),
    Row("absurd", "joint speed 1e9", lambda d: calibration(d, "max_joint_speed_deg_s: 180",
                                                           "max_joint_speed_deg_s: 1.0e+9")),
    Row("absurd", "encoder counts 1e15", lambda d: calibration(d, "encoder_counts_per_rev: 65536",
                                                               "encoder_counts_per_rev: 1000000000000000")),
    Row("absurd", "robot.home a number", lambda d: calibration(
        d, "home: [0.0, -1.5708, 1.5708, -1.5708, -1.5708, 0.0]", "home: 0.0")),
    Row("absurd", "seven joints", lambda d: calibration(
        d, "home: [0.0, -1.5708, 1.5708, -1.5708, -1.5708, 0.0]", "home: [0, 0, 0, 0, 0, 0, 0]")),
    Row("absurd", "five joints", lambda d: calibration(
        d, "home: [0.0, -1.5708, 1.5708, -1.5708, -1.5708, 0.0]", "home: [0, 0, 0, 0, 0]")),
    Row("absurd", "--can-log inside a file", lambda d: [*HARDWARE, "--camera", "synthetic", "--can-log",
                                                        write(d, "file", "x") + "/x.log"]),
    Row("absurd", "CAN_CONFIG a JSON list", lambda d: [*HARDWARE, "--camera", "synthetic"], env=(("CAN_CONFIG", "[1]"),)),
    Row("absurd", "tag id 10**6", lambda d: [*HARDWARE, "--tags", write(
        d, "tags.yaml", (asset("tags") / "registry.yaml").read_text().replace("  0: {", "  1000000: {"))]),
    Row("absurd", "state.json timesteps 1e18", lambda d: run_with(d, {"state.json": {
        "timesteps": 1e18, "episodes": 1, "updates": 1}})),
    Row("absurd", "state.json episodes -5", lambda d: run_with(d, {"state.json": {
        "timesteps": 8, "episodes": -5, "updates": 1}})),
    Row("absurd", "mask.json best_iou 'NaN'", lambda d: masked(d, mask_checkpoint(d, best_iou="NaN"))),
    # ---- bomb: aliases, nesting and endless digits are refused before they cost memory or time ---------
    Row("bomb", "CAN_CONFIG nested 20,000 deep", lambda d: [*HARDWARE, "--camera", "synthetic"],
        env=(("CAN_CONFIG", "[" * 20000 + "]" * 20000),)),
    Row("bomb", "label shard scenario nested 20,000 deep", deep_shard, ("out",)),
    Row("bomb", "demonstrations meta nested 20,000 deep", deep_demonstrations, ("run",)),
    Row("bomb", "YAML alias bomb in a scenario", lambda d: ["simulate", scenario_plan(d, BOMB + QUICK.read_text())]),
    Row("bomb", "YAML alias in buffer_size", lambda d: ["simulate", quick_plan(
        d, "buffer_size: 2", "size: &n 2\nbuffer_size: *n")]),
    Row("bomb", "YAML alias bomb in a calibration", lambda d: [*HARDWARE, "--calibration", write(
        d, "cal.yaml", BOMB + CELL.read_text())]),
    Row("bomb", "YAML nested 100k deep", lambda d: ["simulate", scenario_plan(d, "[" * 100_000 + "]" * 100_000)]),
    Row("bomb", "JSON plan nested 100k deep", lambda d: ["simulate", write(
        d, "plan.json", '{"placements": ' + "[" * 100_000 + "]" * 100_000 + "}")]),
    Row("bomb", "density of 5,001 digits (YAML)", lambda d: ["simulate", quick_plan(
        d, "density: 500", "density: " + "9" * 5001)]),
    Row("bomb", "density 10**400 (JSON)", lambda d: ["simulate", write(d, "plan.json", json.dumps(
        {"preset": "quick", "placements": [PLACEMENT]}).replace('"density": 500', '"density": 1' + "0" * 400))]),
    # ---- oversize: a file past the documented limit is not read -----------------------------------------
    Row("oversize", "scenario over 1 MiB", lambda d: ["simulate", scenario_plan(d, QUICK.read_text() + PAD)]),
    Row("oversize", "plan over 1 MiB", lambda d: ["simulate", write(d, "plan.json", json.dumps(
        {"preset": "quick", "placements": [PLACEMENT]}) + " " * MAX_FILE_BYTES)]),
    Row("oversize", "calibration over 1 MiB", lambda d: [*HARDWARE, "--calibration", write(
        d, "cal.yaml", CELL.read_text() + PAD)]),
    # ---- damaged file: every file of a checkpoint or run folder, one line naming it ---------------------
    Row("damaged", "policy.pt all NaN", lambda d: planner_copy(d, nan_weights)),
    Row("damaged", "policy.pt 200 bytes flipped", lambda d: planner_copy(d, lambda c: flip_bytes(c / "policy.pt"))),
    Row("damaged", "mask.pt random bytes", lambda d: planner_copy(d, lambda c: (c / "mask.pt").write_bytes(
        bytes(range(256)) * 40))),
    Row("damaged", "mask.pt truncated (mask command)", lambda d: masked(d, truncated_mask(d))),
    Row("damaged", "resume: policy.pt random bytes", lambda d: run_with(d, {"policy.pt": bytes(range(256)) * 8})),
    Row("damaged", "resume: policy_optimizer.pt truncated", lambda d: run_with(d, {"policy_optimizer.pt": b"PK\x03\x04"})),
    Row("damaged", "resume: mask optimizer.pt binary", lambda d: run_with(d, {"optimizer.pt": b"\x80\x04junk"})),
    Row("damaged", "resume: dataset.npz truncated", lambda d: run_with(d, {"dataset.npz": b"PK\x03\x04\x14\x00"})),
    Row("damaged", "resume: normalizer.json binary", lambda d: run_with(d, {"normalizer.json": b"\xff\xfe\x00"})),
    Row("damaged", "resume: normalizer.json NaN", lambda d: run_with(d, {"normalizer.json": '{"mean": NaN, '
                                                                                           '"var": 1, "count": 1}'})),
    Row("damaged", "resume: state.json binary", lambda d: run_with(d, {"state.json": b"\x00\x01\x02"})),
    Row("damaged", "resume: episodes.csv binary", lambda d: run_with(d, {"episodes.csv": b"\xff\xfe\x00\x01"})),
    Row("damaged", "resume: updates.csv binary", lambda d: run_with(d, {"updates.csv": b"timesteps\n\xff\xfe\n"})),
    Row("damaged", "drive EDS of random bytes", lambda d: node_eds(d, bytes(range(256)) * 16)),
    Row("damaged", "drive EDS without objects", lambda d: node_eds(d, b"[FileInfo]\nFileName=node.eds\n")),
    Row("damaged", "suction node EDS of random bytes", lambda d: node_eds(d, bytes(range(256)) * 16, "gripper")),
    Row("damaged", "replay model_file malformed XML", lambda d: demo_model(d, "<mujoco><worldbody>")),
    Row("damaged", "replay model_file not MJCF", lambda d: demo_model(d, "<html/>")),
    # ---- damaged folder: a link out of a run or label folder is refused, not followed; one writer -----------
    Row("damaged", "resume: .lock a link out of the run", lambda d: linked_run(d, ".lock")),
    Row("damaged", "resume: tb/ a link out of the run", lambda d: linked_run(d, "tb")),
    Row("damaged", "resume: episodes.csv a link out of the run", lambda d: linked_run(d, "episodes.csv")),
    Row("damaged", "label: a shard of OUT a link", lambda d: label_folder(d, link="shard-00000.npz")),
    Row("damaged", "label: .lock of OUT a link", lambda d: label_folder(d, link=".lock")),
    Row("damaged", "label: OUT holds every record twice (two writers)", lambda d: label_folder(d, shards=2)),
    # ---- unreachable address: a bounded wait, one line, no output folder --------------------------------
    Row("unreachable", "ray address bogus", lambda d: ["label", label_shard(d, "none"), str(d / "out"),
                                                       "--label-backend", "ray", "--ray-address", "bogus"], ("out",)),
    Row("unreachable", "ray address refusing", lambda d: ["label", label_shard(d, "none"), str(d / "out"),
                                                          "--label-backend", "ray", "--ray-address", "127.0.0.1:1"],
        ("out",)),
    # ---- contradictory calibration: refused at load, not mid-run ----------------------------------------
    Row("contradictory", "metres_per_cell not the scenario's inch", lambda d: calibration(
        d, "metres_per_cell: 0.0254", "metres_per_cell: 0.03")),
    Row("contradictory", "principal point outside the image", lambda d: calibration(d, "cx: 320.0", "cx: 900.0")),
    Row("contradictory", "buffer slot 7 m away", lambda d: calibration(d, "origin: [0.05, 0.55, -0.30]",
                                                                       "origin: [7.0, 0.55, -0.30]")),
    Row("contradictory", "all-zero quaternion", lambda d: calibration(
        d, "quaternion: [0.300639, 0.953738, 0.0, 0.0]", "quaternion: [0, 0, 0, 0]")),
]
KINDS = ("typo", "empty", "absurd", "bomb", "oversize", "damaged", "unreachable", "contradictory")


def snapshot(folder: Path) -> dict[str, tuple[int, int]]:
    """Every path under `folder` with its size and modification time."""
    return {str(p.relative_to(folder)): (p.stat().st_size, p.stat().st_mtime_ns) for p in folder.rglob("*")}


@pytest.mark.parametrize("row", ROWS, ids=[f"{r.kind}: {r.name}" for r in ROWS])
def test_refused_with_one_line_exit_2_and_nothing_written(row: Row, tmp_path: Path) -> None:
    argv = [str(a) for a in row.argv(tmp_path)]
    before = snapshot(tmp_path)
    result = CliRunner(env=dict(row.env)).invoke(main, argv)
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert result.exit_code == 2, f"exit {result.exit_code}: {result.output[-600:]}"
    assert len(lines) == 1 and lines[0].startswith("error: "), result.stderr
    assert snapshot(tmp_path) == before, "the command wrote or changed files"
    assert not any((tmp_path / out).exists() for out in row.outputs)


def test_every_class_has_rows() -> None:
    assert {r.kind for r in ROWS} == set(KINDS)


def test_the_typo_is_named_with_a_near_miss() -> None:
    from pallet_suite.errors import ScenarioError
    from pallet_suite.scenario import parse_scenario
    from pallet_suite.yaml_files import parse_yaml

    data = parse_yaml(quick_text("physics:", "phyics:"), ScenarioError, "quick")
    with pytest.raises(ScenarioError, match=r"unknown field 'phyics'; did you mean 'physics'\?"):
        parse_scenario(data)
