"""No orphans: env, labelling and evaluation workers end within seconds of a kill -9 of their parent."""
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from pallet_suite.processes import START_METHOD, context

# A parent with all three kinds of workers alive: two SubprocVecEnv env workers (idle), two labelling
# workers and two evaluation workers (busy); it prints its children's pids, then waits to be killed.
PARENT = """
import os, time
from pathlib import Path
from pallet_suite.evaluation import run_episodes
from pallet_suite.labelling.dataset import Record
from pallet_suite.labelling.farm import LabelFarm
from pallet_suite.labelling.states import mid_episode_queries
from pallet_suite.planners.registry import make_planner
from pallet_suite.scenario import load_scenario
from pallet_suite.train.envs import EnvSpec, make_vec_env

scenario = load_scenario(preset="quick")
venv = make_vec_env(EnvSpec(scenario, mask="heuristic"), envs=2, seed=0)
farm = LabelFarm(scenario, workers=2)
labels = farm.imap([Record(i, q) for i, q in enumerate(mid_episode_queries(scenario, 12, seed=3))])
next(labels)
episodes = run_episodes(scenario, make_planner("dbl", scenario), episodes=500, workers=2)
next(episodes)
me = str(os.getpid())
children = [p.name for p in Path("/proc").iterdir() if p.name.isdigit()
            and (p / "stat").read_text().rsplit(")", 1)[1].split()[1] == me]
print(" ".join(children), flush=True)
time.sleep(300)
"""


def _alive(pid: int) -> bool:
    """Running (a zombie waiting for an init that does not reap counts as dead)."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except FileNotFoundError:
        return False
    return state != "Z"


def test_one_start_method():
    assert START_METHOD == "spawn" and context().get_start_method() == "spawn"


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_workers_end_within_seconds_of_a_kill_9_of_their_parent(tmp_path):
    log = tmp_path / "stderr.txt"  # a file, not a pipe: orphans must not keep the test waiting on it
    with open(log, "w") as stderr:
        parent = subprocess.Popen([sys.executable, "-c", PARENT], stdout=subprocess.PIPE, stderr=stderr, text=True)
    try:
        workers = [int(pid) for pid in parent.stdout.readline().split()]
    finally:
        os.kill(parent.pid, signal.SIGKILL)
        parent.wait()
    killed = time.monotonic()
    assert workers, log.read_text()
    assert len(workers) >= 6  # 2 env + 2 labelling + 2 evaluation workers (+ multiprocessing's resource tracker)
    while any(map(_alive, workers)) and time.monotonic() - killed < 10:
        time.sleep(0.05)
    survivors = [pid for pid in workers if _alive(pid)]
    for pid in survivors:
        os.kill(pid, signal.SIGKILL)
    assert not survivors, f"alive {time.monotonic() - killed:.1f} s after the parent's kill -9: {survivors}"
    assert time.monotonic() - killed < 5
