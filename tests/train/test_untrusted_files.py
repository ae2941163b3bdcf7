"""Loading a shared planner or resuming a run never executes code, whatever file in the folder was tampered with.

Every tensor file (`*.pt`) and array file (`*.npz`) of a run folder and its checkpoint is replaced
in turn by a pickle whose unpickling would write a marker file; the JSON files cannot carry code.
`pallet eval --checkpoint` and `pallet train --resume` must then refuse (exit 1 or 2, one line),
and the marker must never appear.
"""
import pickle
import shutil
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from pallet_suite.cli import main

TINY = ["--preset", "quick", "--envs", "1", "--n-steps", "32", "--label-workers", "1", "--mask-samples", "16"]


class _Payload:
    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return (exec, (f"open({str(self.marker)!r}, 'w').write('ran')",))


@pytest.fixture(scope="module")
def run_folder(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("untrusted") / "run"
    result = CliRunner().invoke(main, ["train", *TINY, "--steps", "64", "--out", str(out), "--warm-start", "greedy",
                                       "--warm-episodes", "1", "--dagger-rounds", "0"])
    assert result.exit_code == 0, result.output
    return out


def _poisoned_files(run: Path) -> list[Path]:
    return sorted(p.relative_to(run) for p in run.rglob("*") if p.suffix in (".pt", ".npz"))


def test_the_run_folder_holds_tensors_and_arrays_only(run_folder):
    names = {p.name for p in run_folder.rglob("*") if p.is_file()}
    assert {"policy.pt", "policy_optimizer.pt", "mask.pt", "optimizer.pt", "dataset.npz",
            "demonstrations.npz"} <= names
    assert not [n for n in names if n.endswith((".pkl", ".zip", ".pickle"))]


def test_no_tampered_file_executes(run_folder, tmp_path):
    files = _poisoned_files(run_folder)
    assert len(files) >= 6
    for relative in files:
        run = tmp_path / relative.as_posix().replace("/", "_")
        shutil.copytree(run_folder, run)
        marker = tmp_path / f"{run.name}.ran"
        payload = pickle.dumps({"weights": _Payload(marker)})
        if relative.suffix == ".npz":  # an object array: numpy stores it as a pickle
            with open(run / relative, "wb") as handle:
                np.savez(handle, data=np.array([_Payload(marker)], dtype=object))
        else:
            (run / relative).write_bytes(payload)
        results = [CliRunner().invoke(main, ["eval", "--checkpoint", str(run), "--preset", "quick", "--episodes", "1",
                                             "--workers", "1", "--json"]),
                   CliRunner().invoke(main, ["train", "--out", str(run), "--resume", "--steps", "96"])]
        if relative.name == "demonstrations.npz":  # read only by a new run's warm start
            results.append(CliRunner().invoke(main, ["train", *TINY, "--steps", "32", "--out", str(run) + "_new",
                                                     "--warm-start", "greedy", "--dagger-rounds", "0",
                                                     "--demonstrations", str(run / relative)]))
        assert not marker.exists(), f"code ran when loading a tampered {relative}"
        touched = [r for r in results if r.exit_code != 0]
        assert touched, f"a tampered {relative} was neither refused by eval nor by resume"
        for result in touched:
            assert result.exit_code in (1, 2) and "Traceback" not in result.output, result.output
