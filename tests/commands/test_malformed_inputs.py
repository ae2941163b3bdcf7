"""Every command, fed malformed input, answers with one line on stderr and exit code 2: never a traceback.

One row per malformed input: the command, a name, and a function that writes what the row needs
under a fresh folder and returns the command line. A new command joins by adding its rows to
CASES; `test_every_command_has_rows` fails until it has some.
"""
from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import h5py
import numpy as np
import pytest
from click.testing import CliRunner

from pallet_suite.cli import COMMANDS, main
from pallet_suite.resources import asset

BOX = {"size": [6, 6, 2], "density": 500, "rigidity": 0.5}
PLACEMENT = {"box": BOX, "cell": [0, 0], "orientation": 0}
QUICK = asset("scenarios") / "quick.yaml"


@dataclass(frozen=True)
class Case:
    """A malformed input of `command`; `argv(folder)` writes its files under `folder` and returns the arguments."""

    command: str
    name: str
    argv: Callable[[Path], list[str]]


def write(folder: Path, name: str, content: object) -> str:
    """Write `content` (text, bytes, or anything else as JSON) to folder/name and return the path."""
    path = folder / name
    path.parent.mkdir(parents=True, exist_ok=True)
    if not isinstance(content, (str, bytes)):
        content = json.dumps(content)
    (path.write_bytes if isinstance(content, bytes) else path.write_text)(content)
    return str(path)


def plan(folder: Path, **changes) -> str:
    """A one-placement plan on the quick preset, with `changes` applied at the top level."""
    return write(folder, "plan.json", {"preset": "quick", "placements": [PLACEMENT], **changes})


def scenario(folder: Path, text: str | bytes | None = None, **changes) -> str:
    """The quick scenario file, or `text`, or quick with top-level YAML `changes` (given as YAML text)."""
    if text is None:
        text = QUICK.read_text() + "".join(f"\n{key}: {value}" for key, value in changes.items())
    return write(folder, "scenario.yaml", text)


def scenario_plan(folder: Path, text: str | bytes | None = None, **changes) -> str:
    """A plan whose scenario is `scenario(folder, text, **changes)`."""
    scenario(folder, text, **changes)
    return write(folder, "plan.json", {"scenario": "scenario.yaml", "placements": [PLACEMENT]})


def quick_with(pallet: str | None = None, boxes: str | None = None) -> str:
    """Quick scenario YAML with its pallet line and/or boxes block replaced."""
    lines = QUICK.read_text().splitlines()
    out, skipping = [], False
    for line in lines:
        if pallet is not None and line.startswith("pallet:"):
            line = f"pallet: {pallet}"
        if boxes is not None and line.startswith("boxes:"):
            out.append(f"boxes: {boxes}")
            skipping = True
            continue
        if skipping and line.startswith("  - "):
            continue
        skipping = False
        out.append(line)
    return "\n".join(out) + "\n"


HUGE_GRID = quick_with(pallet="{length: 120000, width: 120000, max_height: 1000, resolution: 1}")
HUGE_COUNT = quick_with(boxes="[{size: [6, 6, 2], density: 500, rigidity: 0.5, count: 1000000000}]")


def mask_checkpoint(folder: Path, net: str = "cells", **changes) -> str:
    """A learned-mask checkpoint of kind `net` for the quick grid; `changes` go into mask.json
    (`network` entries under their names, `whole` replaces the file)."""
    from pallet_suite.masks.learned import encoding_for, new_model, save_checkpoint
    from pallet_suite.scenario import load_scenario

    encoding = encoding_for(load_scenario(preset="quick"), net)
    path = save_checkpoint(folder / "mask", new_model(encoding, seed=0), encoding)
    meta = json.loads((path / "mask.json").read_text())
    for key, value in changes.items():
        if key == "whole":
            meta = value
        else:
            (meta["network"] if key in meta["network"] else meta)[key] = value
    (path / "mask.json").write_text(json.dumps(meta))
    return str(path)


def run_folder(folder: Path, latest) -> str:
    """A run folder whose latest.json holds `latest`."""
    write(folder, "run/latest.json", latest)
    return str(folder / "run")


def label_shard(folder: Path, damage: str) -> str:
    """A label shard of two quick states, then damaged: truncated, bytes flipped, or an array emptied."""
    from pallet_suite.labelling.dataset import Record, write_shard
    from pallet_suite.labelling.states import mid_episode_queries
    from pallet_suite.scenario import load_scenario

    quick = load_scenario(preset="quick")
    path = folder / "shards" / "shard-00000.npz"
    path.parent.mkdir(parents=True)
    write_shard(path, quick, [Record(i, q) for i, q in enumerate(mid_episode_queries(quick, 2, seed=1))])
    data = path.read_bytes()
    if damage == "truncated":
        path.write_bytes(data[: len(data) // 2])
    elif damage == "corrupted":
        middle = len(data) // 2
        path.write_bytes(data[:middle] + bytes(b ^ 0xFF for b in data[middle:middle + 64]) + data[middle + 64:])
    else:  # an array replaced by one of the wrong shape
        with np.load(path) as stored:
            arrays = {k: stored[k] for k in stored.files}
        arrays[damage] = np.zeros(1, dtype=np.int64)
        np.savez(path, **arrays)
    return str(path.parent)


def demo_file(folder: Path, drop: str | None = None, demos: int = 1,
              env_info: str = json.dumps({"robots": "UR5e", "preset": "quick"})) -> str:
    """A robosuite-layout demo file (data group, env attributes, `demos` demos), with `drop` removed."""
    path = folder / "demo.hdf5"
    with h5py.File(path, "w") as f:
        data = f.create_group("data")
        data.attrs["env"] = "Palletize"
        if drop != "env_info":
            data.attrs["env_info"] = env_info
        for i in range(demos):
            group = data.create_group(f"demo_{i + 1}")
            if drop != "model_file":
                group.attrs["model_file"] = "<mujoco/>"
            if drop != "states":
                group.create_dataset("states", data=np.zeros((2, 3)))
            group.create_dataset("actions", data=np.zeros((1, 7)))
    return str(path)


def training_run(folder: Path, updates: str | bytes) -> str:
    """A run folder with config.json and the given updates.csv."""
    write(folder, "run/config.json", {"steps": 1})
    write(folder, "run/updates.csv", updates)
    return str(folder / "run")


def resumable_run(folder: Path) -> str:
    """A run folder with the settings of `pallet train --preset quick --steps 8 --envs 1` (seed 0)."""
    from pallet_suite.train.agent import AgentConfig
    from pallet_suite.train.run import RunConfig
    from pallet_suite.scenario import load_scenario

    config = RunConfig(scenario=load_scenario(preset="quick").to_dict(), steps=8, envs=1,
                       agent=AgentConfig.fine_tuning(128, 1))
    write(folder, "run/config.json", config.to_dict())
    return str(folder / "run")


def a_file(folder: Path) -> str:
    return write(folder, "file", "not a folder")


NON_UTF8 = b"name: quick\nunit: \xff\xfe inch\n"
CASES = [
    # simulate
    Case("simulate", "non-UTF-8 plan", lambda d: ["simulate", write(d, "p.json", b"\xff\xfe{}")]),
    Case("simulate", "scenario is a number", lambda d: ["simulate", plan(d, scenario=5)]),
    Case("simulate", "preset outside its folder", lambda d: ["simulate", plan(d, preset="../scenarios/quick")]),
    Case("simulate", "preset is a list", lambda d: ["simulate", plan(d, preset=["quick"])]),
    Case("simulate", "preset and scenario both given",
         lambda d: ["simulate", (scenario(d), plan(d, scenario="scenario.yaml"))[1]]),
    Case("simulate", "neither a file nor a bundled plan", lambda d: ["simulate", str(d / "nope")]),
    Case("simulate", "box size true", lambda d: ["simulate", plan(d, placements=[{**PLACEMENT, "box": {
        **BOX, "size": True}}])]),
    Case("simulate", "box size of booleans", lambda d: ["simulate", plan(d, placements=[{**PLACEMENT, "box": {
        **BOX, "size": [True, 6, 2]}}])]),
    Case("simulate", "placements hold a number", lambda d: ["simulate", plan(d, placements=[5])]),
    Case("simulate", "non-UTF-8 scenario", lambda d: ["simulate", scenario_plan(d, NON_UTF8)]),
    Case("simulate", "scenario unit is a list", lambda d: ["simulate", scenario_plan(d, unit="[inch]")]),
    Case("simulate", "scenario name is a mapping", lambda d: ["simulate", scenario_plan(d, name="{a: 1}")]),
    Case("simulate", "scenario orientations are text", lambda d: ["simulate", scenario_plan(d, orientations="'0'")]),
    Case("simulate", "scenario is a list", lambda d: ["simulate", scenario_plan(d, "[1, 2]")]),
    Case("simulate", "grid of 14 billion cells", lambda d: ["simulate", scenario_plan(d, HUGE_GRID)]),
    Case("simulate", "a billion boxes", lambda d: ["simulate", scenario_plan(d, HUGE_COUNT)]),
    Case("simulate", "render is not a png", lambda d: ["simulate", plan(d), "--render", str(d / "out.jpg")]),
    Case("simulate", "render in a file", lambda d: ["simulate", plan(d), "--render", a_file(d) + "/out.png"]),
    Case("simulate", "render is a folder", lambda d: ["simulate", plan(d), "--render", str(d / "dir.png") + "/.."]),
    Case("simulate", "negative noise seed", lambda d: ["simulate", plan(d), "--noise-seed", "-1"]),
    # mask
    Case("mask", "learned without checkpoint", lambda d: ["mask", plan(d), "--box", json.dumps(BOX),
                                                          "--method", "learned"]),
    Case("mask", "box off the grid", lambda d: ["mask", plan(d), "--box", json.dumps({**BOX, "size": [6.5, 6, 2]})]),
    Case("mask", "box size true", lambda d: ["mask", plan(d), "--box", json.dumps({**BOX, "size": True})]),
    Case("mask", "box is a list", lambda d: ["mask", plan(d), "--box", "[6, 6, 2]"]),
    Case("mask", "mask.json is a list", lambda d: ["mask", plan(d), "--box", json.dumps(BOX), "--method", "learned",
                                                   "--checkpoint", mask_checkpoint(d, whole=[1, 2])]),
    Case("mask", "threshold 5.0", lambda d: ["mask", plan(d), "--box", json.dumps(BOX), "--method", "learned",
                                             "--checkpoint", mask_checkpoint(d, threshold=5.0)]),
    Case("mask", "threshold NaN", lambda d: ["mask", plan(d), "--box", json.dumps(BOX), "--method", "learned",
                                             "--checkpoint", mask_checkpoint(d, threshold=float("nan"))]),
    Case("mask", "negative width", lambda d: ["mask", plan(d), "--box", json.dumps(BOX), "--method", "learned",
                                              "--checkpoint", mask_checkpoint(d, width=-4)]),
    Case("mask", "negative U-Net widths", lambda d: ["mask", plan(d), "--box", json.dumps(BOX), "--method", "learned",
                                                     "--checkpoint", mask_checkpoint(d, "unet3d", widths=[-4, 8])]),
    Case("mask", "network is a list", lambda d: ["mask", plan(d), "--box", json.dumps(BOX), "--method", "learned",
                                                 "--checkpoint", mask_checkpoint(d, network=[1])]),
    Case("mask", "render is not a png", lambda d: ["mask", plan(d), "--box", json.dumps(BOX), "--method", "heuristic",
                                                   "--render", str(d / "m.txt")]),
    Case("mask", "negative seed", lambda d: ["mask", plan(d), "--box", json.dumps(BOX), "--seed", "-3"]),
    # label
    Case("label", "truncated shard", lambda d: ["label", label_shard(d, "truncated"), str(d / "out")]),
    Case("label", "corrupted shard", lambda d: ["label", label_shard(d, "corrupted"), str(d / "out")]),
    Case("label", "shard offsets too short", lambda d: ["label", label_shard(d, "offsets"), str(d / "out")]),
    Case("label", "output is a file", lambda d: ["label", label_shard(d, "none"), a_file(d)]),
    Case("label", "negative seed", lambda d: ["label", label_shard(d, "none"), str(d / "out"), "--seed", "-1"]),
    # states
    Case("states", "out is not npz", lambda d: ["states", str(d / "s.txt"), "--preset", "quick"]),
    Case("states", "out in a file", lambda d: ["states", a_file(d) + "/s.npz", "--preset", "quick"]),
    Case("states", "out is a folder", lambda d: ["states", str(d), "--preset", "quick"]),
    Case("states", "zero states", lambda d: ["states", str(d / "s.npz"), "--preset", "quick", "--states", "0"]),
    Case("states", "negative seed", lambda d: ["states", str(d / "s.npz"), "--preset", "quick", "--seed", "-1"]),
    Case("states", "non-UTF-8 scenario", lambda d: ["states", str(d / "s.npz"), "--scenario", scenario(d, NON_UTF8)]),
    Case("states", "a billion boxes", lambda d: ["states", str(d / "s.npz"), "--scenario", scenario(d, HUGE_COUNT)]),
    # label-audit
    Case("label-audit", "zero states", lambda d: ["label-audit", "--preset", "quick", "--states", "0"]),
    Case("label-audit", "zero cells per map", lambda d: ["label-audit", "--preset", "quick", "--cells-per-map", "0"]),
    Case("label-audit", "negative seed", lambda d: ["label-audit", "--preset", "quick", "--seed", "-1"]),
    Case("label-audit", "unknown preset", lambda d: ["label-audit", "--preset", "huge"]),
    Case("label-audit", "wrong-typed scenario", lambda d: ["label-audit", "--scenario", scenario(d, buffer_size="two")]),
    # eval
    Case("eval", "neither a folder nor a bundled checkpoint", lambda d: ["eval", "--checkpoint", "nope"]),
    Case("eval", "neither a file nor a bundled preset", lambda d: ["eval", "--planner", "greedy", "--preset", "mars"]),
    Case("eval", "no planner named, none bundled serves", lambda d: [
        "eval", "--scenario", scenario(d, quick_with(pallet="{length: 30, width: 30, max_height: 10, resolution: 1}")),
        "--episodes", "1"]),
    Case("eval", "latest.json is a list", lambda d: ["eval", "--checkpoint", run_folder(d, [1]), "--preset", "quick"]),
    Case("eval", "latest.json is a number", lambda d: ["eval", "--checkpoint", run_folder(d, 7), "--preset", "quick"]),
    Case("eval", "latest.json points outside", lambda d: ["eval", "--checkpoint", run_folder(
        d, {"checkpoint": "../../etc", "timesteps": 1}), "--preset", "quick"]),
    Case("eval", "non-UTF-8 scenario", lambda d: ["eval", "--planner", "greedy", "--scenario", scenario(d, NON_UTF8)]),
    Case("eval", "wrong-typed scenario", lambda d: ["eval", "--planner", "greedy", "--scenario",
                                                    scenario(d, buffer_size="two")]),
    Case("eval", "preset outside its folder", lambda d: ["eval", "--planner", "greedy", "--preset", "../plans/x"]),
    Case("eval", "render is not a gif or png", lambda d: ["eval", "--planner", "greedy", "--preset", "quick",
                                                          "--render", str(d / "e.mp4")]),
    Case("eval", "negative seed", lambda d: ["eval", "--planner", "greedy", "--preset", "quick", "--seed", "-1"]),
    # demo
    Case("demo", "out is not a png", lambda d: ["demo", "--preset", "quick", "--out", str(d / "d.jpg")]),
    Case("demo", "out in a file", lambda d: ["demo", "--preset", "quick", "--out", a_file(d) + "/d.png"]),
    Case("demo", "latest.json is a list", lambda d: ["demo", "--preset", "quick", "--checkpoint", run_folder(d, [1]),
                                                     "--out", str(d / "d.png")]),
    Case("demo", "negative seed", lambda d: ["demo", "--preset", "quick", "--seed", "-2", "--out", str(d / "d.png")]),
    # train
    Case("train", "resume with another seed", lambda d: ["train", "--preset", "quick", "--steps", "16", "--out",
                                                         resumable_run(d), "--resume", "--seed", "5"]),
    Case("train", "resume with another preset", lambda d: ["train", "--preset", "paper", "--steps", "16", "--out",
                                                           resumable_run(d), "--resume"]),
    Case("train", "resume without a run", lambda d: ["train", "--steps", "16", "--out", str(d), "--resume"]),
    Case("train", "a billion boxes", lambda d: ["train", "--scenario", scenario(d, HUGE_COUNT), "--steps", "8",
                                                "--out", str(d / "run")]),
    # plot
    Case("plot", "text in a number column", lambda d: ["plot", training_run(
        d, "timesteps,mask_iou,utilization\n128,0.5,0.2\n256,high,0.3\n"), "--out", str(d / "t.png")]),
    Case("plot", "text in timesteps", lambda d: ["plot", training_run(
        d, "timesteps,utilization\nlots,0.2\n"), "--out", str(d / "t.png")]),
    Case("plot", "no timesteps column", lambda d: ["plot", training_run(d, "utilization\n0.2\n"),
                                                   "--out", str(d / "t.png")]),
    Case("plot", "non-UTF-8 updates.csv", lambda d: ["plot", training_run(d, b"timesteps,utilization\n\xff\xfe,1\n"),
                                                     "--out", str(d / "t.png")]),
    Case("plot", "out is not a png", lambda d: ["plot", training_run(d, "timesteps\n1\n"), "--out", str(d / "t.svgz")]),
    Case("plot", "out in a file", lambda d: ["plot", training_run(d, "timesteps\n1\n"), "--out", a_file(d) + "/t.png"]),
    # replay
    Case("replay", "no env_info", lambda d: ["replay", demo_file(d, drop="env_info")]),
    Case("replay", "no states", lambda d: ["replay", demo_file(d, drop="states")]),
    Case("replay", "no model_file", lambda d: ["replay", demo_file(d, drop="model_file")]),
    Case("replay", "no demos", lambda d: ["replay", demo_file(d, demos=0)]),
    Case("replay", "env_info not JSON", lambda d: ["replay", demo_file(d, env_info="{not json")]),
    Case("replay", "env_info a list", lambda d: ["replay", demo_file(d, env_info="[1]")]),
    Case("replay", "not hdf5", lambda d: ["replay", write(d, "demo.hdf5", "junk")]),
    Case("replay", "video is not mp4", lambda d: ["replay", demo_file(d), "--video", str(d / "v.gif")]),
    # bench
    Case("bench", "unknown bench", lambda d: ["bench", "warp"]),
    Case("bench", "zero repeats", lambda d: ["bench", "physics", "--repeats", "0"]),
    Case("bench", "negative seed", lambda d: ["bench", "physics", "--seed", "-1", "--repeats", "1"]),
    # deploy
    Case("deploy", "neither a file nor a bundled calibration", lambda d: ["deploy", "--target", "hardware", "--dry-run",
                                                                          "--planner", "dbl", "--calibration", "c9"]),
    Case("deploy", "unknown robosuite robot", lambda d: ["deploy", "--target", "robosuite", "--preset", "quick",
                                                         "--robot", "Robbie"]),
    Case("deploy", "video is not mp4", lambda d: ["deploy", "--target", "robosuite", "--preset", "quick",
                                                  "--video", str(d / "v.avi")]),
    Case("deploy", "record is a file", lambda d: ["deploy", "--target", "robosuite", "--preset", "quick",
                                                  "--record", a_file(d)]),
    Case("deploy", "picture is not png", lambda d: ["deploy", "--target", "hardware", "--dry-run", "--picture",
                                                    str(d / "p.jpg")]),
    Case("deploy", "picture in a file", lambda d: ["deploy", "--target", "hardware", "--dry-run", "--picture",
                                                   a_file(d) + "/p.png"]),
    Case("deploy", "non-UTF-8 calibration", lambda d: ["deploy", "--target", "hardware", "--dry-run",
                                                       "--calibration", write(d, "cal.yaml", NON_UTF8)]),
    Case("deploy", "tags are a list", lambda d: ["deploy", "--target", "hardware", "--dry-run",
                                                 "--tags", write(d, "tags.yaml", "[1, 2]")]),
    Case("deploy", "negative seed", lambda d: ["deploy", "--target", "hardware", "--dry-run", "--seed", "-1"]),
    Case("deploy", "latest.json is a number", lambda d: ["deploy", "--target", "robosuite", "--preset", "quick",
                                                         "--checkpoint", run_folder(d, 3)]),
    Case("deploy", "plan file missing", lambda d: ["deploy", "--target", "robosuite", "--plan", str(d / "no.json")]),
    Case("deploy", "plan not JSON", lambda d: ["deploy", "--target", "hardware", "--dry-run", "--plan",
                                               write(d, "plan.json", "{nope")]),
    Case("deploy", "plan without placements", lambda d: ["deploy", "--target", "robosuite", "--plan",
                                                         plan(d, placements=[])]),
    Case("deploy", "plan box off the pallet", lambda d: ["deploy", "--target", "hardware", "--dry-run", "--plan",
                                                         plan(d, placements=[{**PLACEMENT, "cell": [10, 0]}])]),
    Case("deploy", "plan over the height limit", lambda d: ["deploy", "--target", "robosuite", "--plan",
                                                            plan(d, placements=[{**PLACEMENT, "box": {
                                                                **BOX, "size": [6, 6, 4]}}] * 3)]),
    Case("deploy", "plan and preset", lambda d: ["deploy", "--target", "robosuite", "--plan", plan(d),
                                                 "--preset", "quick"]),
    Case("deploy", "plan and planner", lambda d: ["deploy", "--target", "hardware", "--dry-run", "--plan", plan(d),
                                                  "--planner", "dbl"]),
    Case("deploy", "plan of untagged boxes", lambda d: ["deploy", "--target", "hardware", "--dry-run", "--plan",
                                                        plan(d)]),
    # transport
    Case("transport", "k is zero", lambda d: ["transport", plan(d), "--k", "0"]),
    Case("transport", "k is negative", lambda d: ["transport", plan(d), "--k", "-0.5"]),
    Case("transport", "k above 2 g", lambda d: ["transport", plan(d), "--k", "2.5"]),
    Case("transport", "k is NaN", lambda d: ["transport", plan(d), "--k", "nan"]),
    Case("transport", "unknown axis", lambda d: ["transport", plan(d), "--axis", "z"]),
    Case("transport", "empty plan", lambda d: ["transport", plan(d, placements=[])]),
    Case("transport", "plan that collapses", lambda d: ["transport", plan(d, placements=[PLACEMENT, {
        "box": {"size": [6, 6, 4], "density": 5000, "rigidity": 3}, "cell": [0, 0], "orientation": 0}])]),
    Case("transport", "neither a file nor a bundled plan", lambda d: ["transport", str(d / "nope")]),
    Case("transport", "render is not a png", lambda d: ["transport", plan(d), "--render", str(d / "out.gif")]),
    # assets
    Case("assets", "unknown option", lambda d: ["assets", "--yaml"]),
    # mask-train
    Case("mask-train", "truncated shard", lambda d: ["mask-train", label_shard(d, "truncated"), "--out",
                                                     str(d / "m")]),
    Case("mask-train", "corrupted shard", lambda d: ["mask-train", label_shard(d, "corrupted"), "--out",
                                                     str(d / "m")]),
    Case("mask-train", "out is a file", lambda d: ["mask-train", label_shard(d, "none"), "--out", a_file(d)]),
    Case("mask-train", "negative widths", lambda d: ["mask-train", label_shard(d, "none"), "--out", str(d / "m"),
                                                     "--widths", "-3"]),
]


@pytest.mark.parametrize("case", CASES, ids=[f"{c.command}: {c.name}" for c in CASES])
def test_malformed_input_is_one_line_and_exit_2(case: Case, tmp_path: Path) -> None:
    argv = case.argv(tmp_path)
    assert argv and argv[0] == case.command
    result = CliRunner().invoke(main, argv)
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert result.exit_code == 2, f"exit {result.exit_code}: {result.output}"
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith("error: ")
    assert "Traceback" not in result.output
    assert result.exception is None or isinstance(result.exception, SystemExit)


def test_every_command_has_rows() -> None:
    assert {c.command for c in CASES} == set(COMMANDS)


def test_an_unexpected_exception_is_an_internal_error_exit_1(monkeypatch) -> None:
    def broken(*args, **kwargs):
        raise ZeroDivisionError("boom")

    monkeypatch.setattr("pallet_suite.plan.load_plan", broken)
    result = CliRunner().invoke(main, ["simulate", "assets/plans/example.json"])
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert result.exit_code == 1 and len(lines) == 1
    assert lines[0].startswith("internal error: ZeroDivisionError: boom") and "PALLET_DEBUG" in lines[0]
    monkeypatch.setenv("PALLET_DEBUG", "1")
    result = CliRunner().invoke(main, ["simulate", "assets/plans/example.json"])
    assert result.exit_code == 1 and "Traceback" in result.stderr
