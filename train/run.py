"""One training run: envs, agent, online mask, logs, progress bar, checkpoints and resume.

`RunConfig` is everything that defines a run; it is written to DIR/config.json when the run starts
and read back by `--resume` (only the step target may change). Progress shows utilisation,
end-reason rates over the last 100 episodes, the mask's validation IoU and env steps/s (wall
clock, labelling and mask training included). TensorBoard gets PPO's losses and the same
metrics; `updates.csv` and `episodes.csv` hold them for `pallet plot`.

A checkpoint is written after every `checkpoint_every` policy updates (after PPO has trained on the
rollout, so a resumed run continues from exactly that policy, normaliser, mask, optimiser and
dataset) and at the end. Resuming truncates the CSV logs to the checkpoint's timestep, so a kill
between checkpoints costs only the steps since the last one, and no row is counted twice.
"""
from __future__ import annotations

import math
import time
from collections import deque
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.logger import configure
from tqdm import tqdm

from pallet_suite.errors import CheckpointError, PalletError
from pallet_suite.folder_lock import claim_folder, refuse_links
from pallet_suite.scenario import Scenario, parse_scenario
from pallet_suite.schema import check_keys, mapping
from pallet_suite.train.agent import MASKINGS, POLICIES, AgentConfig, build_agent, normalize, restore_agent, save_agent
from pallet_suite.train.checkpoint import (CONFIG_FILE, DEMONSTRATIONS_FILE, LATEST_FILE, NORMALIZER_FILE, STATE_FILE,
                                           CsvLog, check_run_folder, latest_checkpoint, read_csv, read_json,
                                           read_normalizer, read_state, save_checkpoint, write_json)
from pallet_suite.train.envs import EnvSpec, make_vec_env
from pallet_suite.train.online_mask import CellMaskVecEnv, MaskVecEnv, OnlineMask, OnlineMaskConfig
from pallet_suite.train.warm_start import WarmStartConfig, warm_start

EPISODE_COLUMNS = ("timesteps", "episode", "reward", "length", "end_reason", "utilization", "placed")
UPDATE_COLUMNS = ("timesteps", "update", "wall_s", "steps_per_s", "episodes", "utilization", "reward",
                  "length", "infeasible_rate", "unstable_rate", "success_rate", "mask_iou", "mask_precision",
                  "mask_recall", "dataset", "labelled", "label_s", "mask_train_s")
END_REASONS = ("infeasible", "unstable", "success")
WARM_STARTS = ("none", "greedy", "checkpoint")
WARM_START_FILE = "warm_start.json"
WINDOW = 100


@dataclass(frozen=True)
class RunConfig:
    """A training run's settings (the scenario travels as its dict, so a run folder is self-contained)."""

    scenario: dict
    steps: int
    seed: int = 0
    mask: str = "online"
    selection: str = "policy"
    placement: str = "policy"
    masking: str = "project"
    envs: int = 2
    record_probability: float = 0.1
    checkpoint_every: int = 1
    agent: AgentConfig = field(default_factory=AgentConfig)
    online: OnlineMaskConfig = field(default_factory=OnlineMaskConfig)
    policy: str = "cells"
    warm_start: str = "none"
    warm: WarmStartConfig = field(default_factory=WarmStartConfig)
    demonstrations: str | None = None
    warm_from: str | None = None  # warm_start "checkpoint": the planner the run starts from (bundled name or path)

    def __post_init__(self) -> None:
        if self.steps < 1:
            raise PalletError(f"--steps must be positive, got {self.steps}")
        if self.masking not in MASKINGS:
            raise PalletError(f"unknown masking '{self.masking}' (known: {', '.join(MASKINGS)})")
        if self.policy not in POLICIES:
            raise PalletError(f"unknown policy '{self.policy}' (known: {', '.join(POLICIES)})")
        if self.warm_start not in WARM_STARTS:
            raise PalletError(f"unknown warm start '{self.warm_start}' (known: {', '.join(WARM_STARTS)})")
        if self.policy == "cells" and self.selection == "random":
            raise PalletError("random selection is an ablation of the paper's policy: add --policy paper")
        if self.policy == "cells" and self.masking != "project":
            raise PalletError("the per-cell policy masks its own logits: --masking logits needs --policy paper")
        if self.warm_start != "none" and self.policy != "cells":
            raise PalletError(f"--warm-start {'greedy' if self.warm_start == 'greedy' else 'CHECKPOINT'} needs the "
                              "per-cell policy (--policy cells)")
        if (self.warm_start == "checkpoint") != (self.warm_from is not None):
            raise PalletError("a warm start from a checkpoint names its folder (warm_from), and only then")
        EnvSpec(self.load_scenario(), self.mask, self.selection, self.placement, self.record_probability, self.policy)

    def load_scenario(self) -> Scenario:
        return parse_scenario(self.scenario, source="run config")

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict) -> "RunConfig":
        data = dict(data)
        data.setdefault("policy", "paper")  # runs from before the per-cell policy
        data["online"] = OnlineMaskConfig.migrate(data.get("online", {}))
        data["agent"] = {"critic": "own", **data.get("agent", {})}  # runs from before the shared critic
        for key, kind in (("agent", AgentConfig), ("online", OnlineMaskConfig), ("warm", WarmStartConfig)):
            given = mapping(data.get(key, {}), f"run config {key}", CheckpointError,
                            [f.name for f in fields(kind)])
            data[key] = kind(**given)
        check_keys(data, [f.name for f in fields(cls)], "run config", CheckpointError)
        return cls(**data)


def checkpoint_reference(value: str) -> str:
    """How a run's config names the checkpoint it warm-starts from: a bundled planner by its name (so the run
    folder reads the same on every machine), any other folder by its absolute path; PalletError if neither."""
    from pallet_suite.bundled import bundled_names, resolve_asset

    path = resolve_asset("checkpoints", value)
    return value if not Path(value).exists() and value in bundled_names("checkpoints") else str(path.resolve())


def warm_source(path: str | Path, scenario: Scenario) -> tuple[Path, "RunConfig"]:
    """The checkpoint folder a warm start takes its planner from and that planner's run config; CheckpointError
    in one line unless it holds a per-cell policy that serves `scenario` (so a run folder is made only for a
    warm start that can happen)."""
    from pallet_suite.bundled import resolve_asset
    from pallet_suite.train.planner import check_serves

    source = latest_checkpoint(resolve_asset("checkpoints", path))
    trained = RunConfig.from_dict(read_json(source / CONFIG_FILE))
    if trained.policy != "cells":
        raise CheckpointError(f"{path}: has the paper's factorised policy; a warm start needs a per-cell policy")
    check_serves(path, trained.load_scenario(), scenario)
    return source, trained


class Progress(BaseCallback):
    """Logs, progress bar, mask updates at rollout end and checkpoints after each policy update."""

    def __init__(self, run: "TrainingRun", show: bool) -> None:
        super().__init__()
        self.run, self.show = run, show
        self.recent: deque[dict] = deque(logged_episodes(run.out / "episodes.csv"), maxlen=WINDOW)
        self.queries: list = []
        self.bar: tqdm | None = None
        self.last = {"mask_iou": float("nan")}
        self.pending_checkpoint = False

    def _on_training_start(self) -> None:
        self.start_steps, self.start_time = self.num_timesteps, time.perf_counter()
        self.update_time, self.update_steps = self.start_time, self.num_timesteps
        self.bar = tqdm(total=self.run.config.steps, initial=self.num_timesteps, desc=f"train {self.run.name}",
                        unit="step", disable=not self.show, dynamic_ncols=True)

    def _on_step(self) -> bool:
        for info in self.locals["infos"]:
            if "mask_query" in info:
                self.queries.append(info["mask_query"])
            episode = info.get("episode")
            if episode is not None:
                self.run.episode_count += 1
                row = {"timesteps": self.num_timesteps, "episode": self.run.episode_count, "reward": episode["r"],
                       "length": episode["l"], "end_reason": episode.get("end_reason") or "truncated",
                       "utilization": episode.get("utilization"), "placed": episode.get("placed")}
                self.recent.append(row)
                self.run.episodes.append(row)
        self.bar.update(self.num_timesteps - self.bar.n)
        return True

    def summary(self) -> dict:
        """Rolling means and end-reason rates over the last WINDOW episodes."""
        rows = list(self.recent)
        if not rows:
            return {key: float("nan") for key in ("utilization", "reward", "length", *[f"{r}_rate" for r in END_REASONS])}
        out = {key: float(np.mean([float(r[key]) for r in rows])) for key in ("utilization", "reward", "length")}
        out.update({f"{reason}_rate": float(np.mean([r["end_reason"] == reason for r in rows]))
                    for reason in END_REASONS})
        return out

    def _on_rollout_end(self) -> None:
        row = {"timesteps": self.num_timesteps, "update": self.run.update_count + 1, "episodes": len(self.recent)}
        if self.run.online is not None:
            metrics = self.run.online.update(self.queries)
            self.queries = []
            row.update(mask_iou=metrics.iou, mask_precision=metrics.precision, mask_recall=metrics.recall,
                       dataset=metrics.dataset, labelled=metrics.labelled, label_s=metrics.label_s,
                       mask_train_s=metrics.train_s)
            self.last["mask_iou"] = metrics.iou
        now = time.perf_counter()
        row.update(self.summary(), wall_s=now - self.start_time,
                   steps_per_s=(self.num_timesteps - self.update_steps) / max(now - self.update_time, 1e-9))
        self.update_time, self.update_steps = now, self.num_timesteps
        self.run.update_count += 1
        self.run.updates.append(row)
        for key, value in row.items():
            if key not in ("timesteps", "update") and isinstance(value, float) and math.isfinite(value):
                self.logger.record(f"pallet/{key}", value)
        self.bar.set_postfix(util=f"{row['utilization']:.2f}", inf=f"{row['infeasible_rate']:.2f}",
                             uns=f"{row['unstable_rate']:.2f}", suc=f"{row['success_rate']:.2f}",
                             iou=f"{self.last['mask_iou']:.3f}", sps=f"{row['steps_per_s']:.1f}")
        self.pending_checkpoint = self.run.update_count % self.run.config.checkpoint_every == 0

    def _on_rollout_start(self) -> None:
        if self.pending_checkpoint:  # PPO has just trained on the last rollout
            self.run.checkpoint()
            self.pending_checkpoint = False

    def _on_training_end(self) -> None:
        self.bar.close()


def logged_episodes(path: Path) -> list[dict]:
    """The last WINDOW episodes in a run's episodes.csv, so a resumed run's rolling figures carry on
    from where its checkpoint left them instead of restarting from a handful of episodes."""
    rows = read_csv(path)[-WINDOW:]
    try:
        return [{**row, **{key: float(row[key]) for key in ("utilization", "reward", "length")}} for row in rows]
    except (KeyError, TypeError, ValueError) as exc:
        raise PalletError(f"{path}: not an episode log of this version ({type(exc).__name__}: {exc})") from None


RUN_FOLDER = ("*",)  # every entry of a run folder is the run's own (see train/checkpoint.py): none may be a link


class TrainingRun:
    """A run folder, live: build or resume with `open`, then `train`.

    `open` claims the folder (pallet_suite.folder_lock): one trainer at a time, no symbolic links in
    it, and a killed trainer's temporary files removed (`claim.note()` says which).
    """

    def __init__(self, out: str | Path, config: RunConfig) -> None:
        self.out, self.config = Path(out), config
        self.name = self.out.name
        self.scenario = config.load_scenario()
        self.episode_count = self.update_count = 0
        self.online: OnlineMask | None = None

    @classmethod
    def open(cls, out: str | Path, config: RunConfig | None, resume: bool, steps: int | None = None) -> "TrainingRun":
        """A new run in an empty/new folder, or (resume) the run found there with an optional new step target."""
        out = Path(out)
        refuse_links(out, RUN_FOLDER)  # before anything in it is read: a linked checkpoint or tb/ is not followed
        if resume:
            if not (out / CONFIG_FILE).is_file():
                raise PalletError(f"nothing to resume in {out} (no {CONFIG_FILE})")
            saved = RunConfig.from_dict(read_json(out / CONFIG_FILE))
            config = replace(saved, steps=steps or saved.steps)
            if (out / LATEST_FILE).is_file():
                check_run_folder(out)  # before the lock and config.json are written: a damaged run stays as it was
        elif (out / LATEST_FILE).exists() or (out / CONFIG_FILE).exists():
            raise PalletError(f"{out} already holds a training run; pass --resume to continue it")
        if config is None:
            raise PalletError("a new run needs its settings")
        out.mkdir(parents=True, exist_ok=True)
        claim = claim_folder(out, "trained", RUN_FOLDER)  # held until `train` ends: a second trainer here refuses
        try:
            write_json(out / CONFIG_FILE, config.to_dict())
            run = cls(out, config)
        except BaseException:
            claim.release()
            raise
        run.claim = claim
        return run

    # ---- building ----------------------------------------------------------------------------
    def _build(self, progress: bool):
        config = self.config
        spec = EnvSpec(self.scenario, config.mask, config.selection, config.placement, config.record_probability,
                       config.policy)
        venv = make_vec_env(spec, config.envs, config.seed)
        if config.mask == "online":
            self.online = OnlineMask(self.scenario, config.online, config.seed)
            venv = (CellMaskVecEnv(venv, self.online.provider, self.scenario) if config.policy == "cells" else
                    MaskVecEnv(venv, self.online.provider, self.scenario, config.selection, config.seed))
        venv = normalize(venv, config.agent)
        model = build_agent(venv, config.agent, config.masking, config.seed, policy=config.policy)
        model.set_logger(configure(str(self.out / "tb"), ["tensorboard"]))
        self.venv, self.model = venv, model
        if (self.out / LATEST_FILE).is_file():
            folder = latest_checkpoint(self.out)
            state = read_state(folder)
            restore_agent(model, venv, folder, state["timesteps"])
            self.episode_count, self.update_count = state["episodes"], state["updates"]
            if self.online is not None:
                self.online.load(folder)
            for name in ("episodes.csv", "updates.csv"):
                CsvLog.truncate(self.out / name, model.num_timesteps)
            return
        for name in ("episodes.csv", "updates.csv"):  # rows of a run killed before its first checkpoint
            CsvLog.truncate(self.out / name, 0)
        if config.warm_start == "greedy":
            self._warm_start(progress)
        elif config.warm_start == "checkpoint":
            self._warm_from_checkpoint()

    def _warm_start(self, progress: bool) -> None:
        """Clone greedy into the fresh policy, keep the demonstrations, checkpoint at step 0."""
        given = self.config.demonstrations
        kept = self.out / DEMONSTRATIONS_FILE
        source = given if given is not None else (kept if kept.is_file() else None)
        figures = warm_start(self.model.policy, self.scenario, self.config.warm, self.config.seed,
                             demonstrations=source, out=kept, progress=progress,
                             log=tqdm.write if progress else (lambda _: None))
        write_json(self.out / WARM_START_FILE, figures)
        self.checkpoint()

    def _warm_from_checkpoint(self) -> None:
        """Start from a trained planner's policy, reward normaliser and learned mask (the run's own optimisers,
        dataset and counters start afresh), checkpoint at step 0: a fine-tune for this run's scenario."""
        from pallet_suite.train.agent import load_policy_weights

        source, trained = warm_source(self.config.warm_from, self.scenario)
        load_policy_weights(self.model.policy, source)
        if (source / NORMALIZER_FILE).is_file():  # without one (the bundled paper planner) the run's starts afresh
            mean, var, count = read_normalizer(source)
            self.venv.ret_rms.mean, self.venv.ret_rms.var, self.venv.ret_rms.count = (np.float64(mean), np.float64(var),
                                                                                      count)
        mask = self.online is not None and trained.mask == "online"
        if mask:
            self.online.load_weights(source)
        write_json(self.out / WARM_START_FILE, {"from": str(source), "trained_on": trained.scenario["name"],
                                                "timesteps": read_state(source)["timesteps"], "mask": mask})
        self.checkpoint()

    # ---- checkpoints -------------------------------------------------------------------------
    def checkpoint(self) -> Path:
        """Policy, normaliser, mask (weights, optimiser, dataset) and counters, atomically."""

        def fill(folder: Path) -> None:
            save_agent(self.model, self.venv, folder)
            write_json(folder / CONFIG_FILE, self.config.to_dict())
            write_json(folder / STATE_FILE, {"timesteps": int(self.model.num_timesteps),
                                             "episodes": self.episode_count, "updates": self.update_count})
            if self.online is not None:
                self.online.save(folder)

        folder = save_checkpoint(self.out, int(self.model.num_timesteps), fill)
        if self.online is not None:
            from pallet_suite.masks.learned import save_checkpoint as save_mask

            save_mask(self.out, self.online.model, self.online.encoding)
        return folder

    # ---- training ----------------------------------------------------------------------------
    def train(self, progress: bool = True) -> dict:
        """Train up to `config.steps` env steps; returns the last update's metrics."""
        self._build(progress)
        episodes = CsvLog(self.out / "episodes.csv", EPISODE_COLUMNS)
        updates = CsvLog(self.out / "updates.csv", UPDATE_COLUMNS)
        self.episodes, self.updates = _Sink(episodes), _Sink(updates)
        self.update_rows = self.updates.rows
        try:
            remaining = self.config.steps - self.model.num_timesteps
            if remaining > 0:
                callback = Progress(self, progress)
                self.model.learn(total_timesteps=remaining, reset_num_timesteps=False, callback=callback,
                                 progress_bar=False)
                self.checkpoint()
        finally:
            episodes.close()
            updates.close()
            if self.online is not None:
                self.online.close()
            self.venv.close()
            self.claim.release()
        return self.updates.rows[-1] if self.updates.rows else {}


class _Sink:
    """Appends rows to a CsvLog and keeps this session's rows."""

    def __init__(self, log: CsvLog) -> None:
        self.log, self.rows = log, []

    def append(self, row: dict) -> None:
        self.log.append(row)
        self.rows.append(row)
