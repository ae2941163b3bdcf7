"""Online mask learning inside the PPO loop: batched inference in the main process, labelling and
retraining at every policy update.

Where inference runs: in the main process, between env steps. `MaskVecEnv` sits between PPO and
the env processes; when PPO hands it the actions of all K envs, it rebuilds each env's pallet from
the observation it already holds (`pallet_suite.train.observation`), asks the learned mask once, batched, for
the K chosen (box, orientation) maps, and sends each env its action together with its map. The
network therefore exists once: the env processes never hold weights, nothing is broadcast after a
mask update (the next step already uses the new weights), and K single-box forward passes become
one batched pass. The cost is a 25 x 25 bool map per env per step through the pipe (~600 bytes).

`OnlineMask` owns the network, the FIFO dataset, the optimiser and the labelling farm. `update`
takes the queries the envs recorded during the rollout (the paper's recording policy, applied in
`pallet_suite.train.envs.TrainEnv`, thinned here by its schedule once validation IoU stops rising), appends to
the dataset the labels of the previous update's queries, hands this rollout's queries to the farm,
trains on a fixed number of samples (`samples_per_update`, drawn as epochs over the training
split, at most `max_passes` passes while the split is small) and returns the validation scores on
the newest `val_records` validation records. The network starts random and no heuristic is
involved anywhere.

Labels overlap the rollout: the farm's processes (a local pool, or Ray actors on this machine or
a cluster) label update t's queries while the mask trains and the policy collects rollout t + 1,
so each label reaches the dataset exactly one update after its query was recorded. Accounting:
each query sent to the farm gets the dataset id it will have (`dataset.added` plus the queries
still out), results enter in id order, and the queries still out are saved with every checkpoint
(`pending.npz`) and resubmitted on `load`, so a kill loses no query and stores none twice (work
the farm finished after the last checkpoint is redone). With `labels="sparse"` a training record
carries labels only for the cells the policy chose (its 5 x 5 window) and 6 random cells needing
physics (`pallet_suite.labelling.sparse`, a masked loss in `pallet_suite.train.mask_training`); validation ids
are always labelled fully, so the reported IoU is over full maps either way.

Why a sample budget rather than "N epochs": the dataset grows by ~20 records per rollout while a
gradient step on 32 maps costs ~0.9 s on one core, so epochs over a growing FIFO made mask training
three quarters of the wall clock (48 batches per update once the dataset passed 500 records). A
fixed budget keeps each update's cost constant and still trains each new record many times over
its life in the FIFO; while the dataset is tiny it means `max_passes` small-batch epochs (24
gradient steps), which is what a random mask that allows nothing needs to be corrected fast.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np
import torch
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper

from pallet_suite.cells import MASK_CHANNELS
from pallet_suite.envs.palletize import marginal_action_mask
from pallet_suite.errors import CheckpointError, PalletError
from pallet_suite.labelling.dataset import Record, read_shard, write_shard
from pallet_suite.labelling.farm import BACKENDS, LabelFarm
from pallet_suite.labelling.labeller import LabelConfig
from pallet_suite.labelling.sparse import sparse_request
from pallet_suite.labelling.states import Query
from pallet_suite.masks.cellnet import CellMaskNet
from pallet_suite.masks.learned import LearnedMask, encoding_for, load_checkpoint, new_model, save_checkpoint
from pallet_suite.scenario import Scenario
from pallet_suite.tensors import load_tensors
from pallet_suite.train.mask_dataset import DEFAULT_CAPACITY, MaskDataset, RecordingPolicy, is_validation
from pallet_suite.train.mask_training import TrainConfig, train_mask
from pallet_suite.train.observation import ObservationCodec

DATASET_FILE = "dataset.npz"
OPTIMIZER_FILE = "optimizer.pt"
PENDING_FILE = "pending.npz"  # queries handed to the farm whose labels had not arrived at the checkpoint
LABELS = ("sparse", "full")


@dataclass(frozen=True)
class OnlineMaskConfig:
    """How the mask learns during training: sample budget per update, batches, validation, farm, FIFO,
    sparse or full labels for training records, and where the farm runs (`label_backend`, and for
    Ray the cluster `ray_address`; None: RAY_ADDRESS if set, else a private instance)."""

    samples_per_update: int = 384
    batch_size: int = 32
    lr: float = 3e-3
    label_workers: int = 2
    capacity: int = DEFAULT_CAPACITY
    val_records: int = 512
    max_passes: int = 12
    net: str = "cells"
    labels: str = "sparse"
    label_backend: str = "pool"
    ray_address: str | None = None

    def __post_init__(self) -> None:
        for name in ("samples_per_update", "batch_size", "label_workers", "val_records", "max_passes"):
            if getattr(self, name) < 1:
                raise PalletError(f"online mask {name} must be positive, got {getattr(self, name)}")
        if self.labels not in LABELS:
            raise PalletError(f"online mask labels must be one of {', '.join(LABELS)}, got {self.labels!r}")
        if self.label_backend not in BACKENDS:
            raise PalletError(f"unknown label backend {self.label_backend!r} (known: {', '.join(BACKENDS)})")

    @staticmethod
    def migrate(settings: dict) -> dict:
        """Settings written before the sample budget (epochs x batches per epoch, whole-split validation)
        in today's terms: the samples one such update spent once the dataset was large, and validation
        on the whole split. Other settings pass through unchanged."""
        settings = {"net": "unet3d", **settings}  # runs from before the per-cell network used the U-Net
        settings = {"labels": "full", **settings}  # and before sparse labels, full maps
        legacy = {"epochs", "max_batches", "min_batches"}
        if not legacy & set(settings):
            return dict(settings)
        out = {k: v for k, v in settings.items() if k not in legacy}
        batch_size = int(settings.get("batch_size", 32))
        per_update = max(int(settings.get("epochs", 3)) * int(settings.get("max_batches", 16)),
                         int(settings.get("min_batches", 0)))
        out.setdefault("samples_per_update", per_update * batch_size)
        out.setdefault("val_records", int(settings.get("capacity", DEFAULT_CAPACITY)))
        return out

    def schedule_for(self, train_records: int) -> tuple[int, int, int]:
        """(epochs, batch size, batches per epoch) that spend `samples_per_update` samples, or `max_passes`
        passes over a training split too small for that: batches of at most half the split (the
        one-cycle schedule needs two per epoch), epochs that are whole passes over the split except
        the last, which the budget cuts short."""
        batch_size = max(1, min(self.batch_size, train_records // 2))
        samples = min(self.samples_per_update, self.max_passes * train_records)
        steps = max(2, math.ceil(samples / batch_size))
        per_epoch = min(steps, max(2, train_records // batch_size))
        return math.ceil(steps / per_epoch), batch_size, per_epoch


class MaskVecEnv(VecEnvWrapper):
    """Runs the learned mask for all envs at once in this process and sends each env its map.

    With `selection="random"` the slot is drawn here (uniform over filled slots), since the map
    must be for the box the env will place. `env_method("action_masks")` (MaskablePPO) is answered
    here too, from one batched pass over every (slot, orientation) of every env.
    """

    def __init__(self, venv: VecEnv, mask: LearnedMask, scenario: Scenario, selection: str = "policy",
                 seed: int = 0) -> None:
        super().__init__(venv)
        self.mask, self.scenario, self.selection = mask, scenario, selection
        self.decoder = ObservationCodec(scenario)
        self.rng = np.random.default_rng([seed, 11])
        self._obs: dict[str, np.ndarray] | None = None
        self._maps: np.ndarray | None = None  # (K, N, O, L, W) from the last action_masks call

    def reset(self):
        self._obs, self._maps = self.venv.reset(), None
        return self._obs

    def step_async(self, actions: np.ndarray) -> None:
        actions = np.array(actions, dtype=np.int64, copy=True)
        grid = self.scenario.grid_shape[:2]
        maps = np.zeros((self.num_envs, *grid), dtype=bool)
        requests, where = [], []
        for i in range(self.num_envs):
            buffer = self.decoder.buffer(self._obs["buffer"][i])
            if self.selection == "random":
                filled = [s for s, b in enumerate(buffer) if b is not None]
                if filled:
                    actions[i, 0] = filled[int(self.rng.integers(len(filled)))]
            slot, index = int(actions[i, 0]), int(actions[i, 1])
            if buffer[slot] is None:
                continue
            if self._maps is not None:
                maps[i] = self._maps[i, slot, index]
                continue
            requests.append((self.decoder.state(self._obs["pallet"][i]), buffer[slot],
                             self.scenario.orientations[index]))
            where.append(i)
        if requests:
            maps[where] = self.mask.feasible_batch(requests)
        self._maps = None
        self.venv.step_async([(action, m) for action, m in zip(actions, maps)])

    def step_wait(self):
        obs, rewards, dones, infos = self.venv.step_wait()
        self._obs = obs
        return obs, rewards, dones, infos

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs) -> list:
        if method_name != "action_masks":
            return self.venv.env_method(method_name, *method_args, indices=indices, **method_kwargs)
        self._maps = self._all_maps()
        masks = [marginal_action_mask(m) for m in self._maps]
        chosen = range(self.num_envs) if indices is None else ([indices] if isinstance(indices, int) else indices)
        return [masks[i] for i in chosen]

    def _all_maps(self) -> np.ndarray:
        """bool[K, N, O, L, W]: the mask for every env, slot and orientation (empty slots False)."""
        n, orientations = self.scenario.buffer_size, self.scenario.orientations
        out = np.zeros((self.num_envs, n, len(orientations), *self.scenario.grid_shape[:2]), dtype=bool)
        requests, where = [], []
        for i in range(self.num_envs):
            state = self.decoder.state(self._obs["pallet"][i])
            for slot, box in enumerate(self.decoder.buffer(self._obs["buffer"][i])):
                if box is None:
                    continue
                for index, orientation in enumerate(orientations):
                    requests.append((state, box, orientation))
                    where.append((i, slot, index))
        if requests:
            result = self.mask.feasible_batch(requests)
            for (i, slot, index), m in zip(where, result):
                out[i, slot, index] = m
        return out


class CellMaskVecEnv(VecEnvWrapper):
    """The learned mask for the per-cell policy: narrows each observation's `allowed` maps in this process.

    The env processes compute every option's channels and their fit maps (`pallet_suite.train.cell_obs`); here
    one batched forward pass over all option rows of all envs turns the mask channels into the
    network's verdict, and `allowed` becomes fit and verdict. The chosen option's map goes to its env
    with the action, so the env's projection is the identity and its verdict matches the policy's
    view. Random selection is not offered with the per-cell policy (the slot is part of its action).
    """

    def __init__(self, venv: VecEnv, mask: LearnedMask, scenario: Scenario) -> None:
        super().__init__(venv)
        self.mask, self.orientations = mask, len(scenario.orientations)
        self._obs: dict[str, np.ndarray] | None = None

    def _narrow(self, obs: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        used = (obs["rows"] >= 0) & (obs["allowed"].reshape(*obs["rows"].shape, -1).max(axis=2) > 0)
        if used.any():
            inputs = obs["cells"][used][:, list(MASK_CHANNELS)]
            verdict = self.mask.feasible_encoded(inputs)
            obs["allowed"][used] = obs["allowed"][used] * verdict
        self._obs = obs
        return obs

    def reset(self):
        return self._narrow(self.venv.reset())

    def step_async(self, actions: np.ndarray) -> None:
        actions = np.asarray(actions, dtype=np.int64)
        grid = self._obs["allowed"].shape[2:]
        sent = []
        for i, action in enumerate(actions):
            row = int(action[0]) * self.orientations + int(action[1])
            k = np.flatnonzero(self._obs["rows"][i] == row)
            given = self._obs["allowed"][i, k[0]] > 0.5 if len(k) else np.zeros(grid, dtype=bool)
            sent.append((action, given))
        self.venv.step_async(sent)

    def step_wait(self):
        obs, rewards, dones, infos = self.venv.step_wait()
        for info in infos:  # the terminal observation is read for the value bootstrap: narrow it too
            terminal = info.get("terminal_observation")
            if terminal is not None:
                batch = self._narrow({k: v[None] for k, v in terminal.items()})
                info["terminal_observation"] = {k: v[0] for k, v in batch.items()}
        return self._narrow(obs), rewards, dones, infos


@dataclass(frozen=True)
class UpdateMetrics:
    """What one mask update did: records whose labels arrived (and entered the dataset), dataset
    size, validation scores, seconds waiting for labels and training, queries sent to the farm,
    simulations behind the arrived labels, and the share of ordinary recorded steps kept."""

    labelled: int
    dataset: int
    iou: float
    precision: float
    recall: float
    label_s: float
    train_s: float
    submitted: int = 0
    sims: int = 0
    record_fraction: float = 1.0


class OnlineMask:
    """The learned mask of a training run: network, FIFO dataset, optimiser and labelling farm."""

    def __init__(self, scenario: Scenario, config: OnlineMaskConfig = OnlineMaskConfig(), seed: int = 0) -> None:
        self.scenario, self.config, self.seed = scenario, config, seed
        self.encoding = encoding_for(scenario, config.net)
        self.model = new_model(self.encoding, seed=seed)
        self.provider = LearnedMask(self.model, self.encoding)
        self.dataset = MaskDataset(scenario, config.capacity)
        self.optimizer = torch.optim.AdamW(self.model.parameters(), lr=config.lr, weight_decay=1e-5)
        self.recording = RecordingPolicy()
        self.updates = 0
        self.best_iou: float | None = None  # best validation IoU so far, and updates since it last rose
        self.stale = 0
        self.pending: list[Record] = []     # at the farm, in id order; ids follow the dataset's
        self._farm: LabelFarm | None = None

    def requests(self, queries: Sequence[Query]) -> list[Record]:
        """The farm's jobs for a rollout's queries: ordinary steps thinned by the recording schedule,
        ids continuing after the dataset and the jobs still out, sparse except on validation ids."""
        rng = np.random.default_rng([self.seed, 13, self.updates])
        kept = [q for q in queries if self.recording.keep(q.failed, self.stale, rng)]
        first = self.dataset.added + len(self.pending)
        return [Record(i, q, labelled=None if self.config.labels == "full" or is_validation(i) else sparse_request(q))
                for i, q in enumerate(kept, start=first)]

    def submit(self, records: Sequence[Record]) -> None:
        """Hand jobs to the farm (started on first use) without waiting for them."""
        if not records:
            return
        if self._farm is None:
            # Labels judge the arm's reach only for a network that can learn it (it sees cell positions);
            # a mask trained before that keeps learning stability alone.
            labels = LabelConfig(arm_reach=isinstance(self.model, CellMaskNet) and self.model.config.arm_reach)
            self._farm = LabelFarm(self.scenario, workers=self.config.label_workers, backend=self.config.label_backend,
                                   config=labels, address=self.config.ray_address)
        self._farm.submit(records)
        self.pending.extend(records)

    def collect(self) -> tuple[list[Record], int]:
        """Wait for every pending job; the labelled records in id order and their simulation count."""
        if not self.pending:
            return [], 0
        if self._farm is None:  # closed since they were sent: the jobs go to a fresh farm
            out, self.pending = self.pending, []
            self.submit(out)
        jobs = {r.index: r for r in self.pending}
        results = sorted(self._farm.collect(), key=lambda item: item.index)
        if [item.index for item in results] != sorted(jobs):
            raise PalletError("the labelling farm returned other records than were pending")
        self.pending = []
        return ([Record(item.index, jobs[item.index].query, item.label, item.labelled) for item in results],
                sum(item.sims for item in results))

    def update(self, queries: Sequence[Query]) -> UpdateMetrics:
        """Store the labels that arrived, send this rollout's queries to the farm, train, score on validation."""
        started = time.perf_counter()
        arrived, sims = self.collect()
        if arrived and arrived[0].index != self.dataset.added:
            raise PalletError(f"labels for record {arrived[0].index} arrived, the dataset expects {self.dataset.added}")
        self.dataset.extend(arrived)
        labelled = time.perf_counter()
        fraction = self.recording.fraction(self.stale)
        jobs = self.requests(queries)
        self.submit(jobs)
        scores = {"iou": float("nan"), "precision": float("nan"), "recall": float("nan")}
        train_records = len(self.dataset.split("train"))
        if train_records >= 2 and self.dataset.split("val"):
            epochs, batch_size, per_epoch = self.config.schedule_for(train_records)
            config = TrainConfig(batch_size=batch_size, lr=self.config.lr, max_batches=per_epoch, patience=epochs,
                                 max_val_records=self.config.val_records, seed=self.seed + self.updates)
            result = train_mask(self.model, self.dataset, epochs, config, self.encoding,
                                optimizer=self.optimizer, progress=False)
            scores = {k: getattr(result.best, k) for k in scores}
            self._track(scores["iou"])
        self.model.eval()
        self.updates += 1
        return UpdateMetrics(len(arrived), len(self.dataset), scores["iou"], scores["precision"], scores["recall"],
                             labelled - started, time.perf_counter() - labelled, len(jobs), sims, fraction)

    def _track(self, iou: float) -> None:
        """Count updates since validation IoU last rose by the recording policy's `min_gain`."""
        if not math.isfinite(iou):
            return
        if self.best_iou is None or iou > self.best_iou + self.recording.min_gain:
            self.best_iou, self.stale = iou, 0
        else:
            self.stale += 1

    def save(self, folder: str | Path) -> None:
        """Network (the `learned` mask's checkpoint format), optimiser, dataset and pending jobs into `folder`."""
        folder = Path(folder)
        save_checkpoint(folder, self.model, self.encoding,
                        extra={"updates": self.updates, "best_iou": self.best_iou, "stale": self.stale})
        torch.save(self.optimizer.state_dict(), folder / OPTIMIZER_FILE)
        if len(self.dataset):
            self.dataset.save(folder / DATASET_FILE)
        if self.pending:
            write_shard(folder / PENDING_FILE, self.scenario, self.pending)

    def load(self, folder: str | Path) -> None:
        """Restore what `save` wrote: the saved network (its own widths, whatever today's default), the
        optimiser over it, the dataset and the schedule's state, and resubmit the jobs that were out;
        `provider` keeps serving, now with the restored network."""
        folder = Path(folder)
        model, encoding, meta = load_checkpoint(folder, self.scenario)
        self.model = self.provider.model = model.eval()
        self.encoding = self.provider.encoding = encoding
        self.optimizer = torch.optim.AdamW(self.model.parameters(), lr=self.config.lr, weight_decay=1e-5)
        self.updates = int(meta.get("updates", 0))
        self.best_iou, self.stale = meta.get("best_iou"), int(meta.get("stale", 0))
        if (folder / OPTIMIZER_FILE).is_file():
            try:
                self.optimizer.load_state_dict(load_tensors(folder / OPTIMIZER_FILE))
            except (ValueError, KeyError, RuntimeError) as exc:
                raise CheckpointError(f"{folder / OPTIMIZER_FILE}: does not fit this mask network ({exc})") from None
        if (folder / DATASET_FILE).is_file():
            self.dataset = MaskDataset.load(folder / DATASET_FILE, self.scenario, self.config.capacity)
        self.close()
        self.pending = []  # what this object had sent is superseded by the checkpoint's jobs
        if (folder / PENDING_FILE).is_file():
            self.submit(read_shard(folder / PENDING_FILE, self.scenario)[1])

    def load_weights(self, folder: str | Path) -> None:
        """Take another run's trained mask network as this run's starting point; the encoding (the scales boxes
        are read on, those of this run's scenario, as its policy reads them), optimiser, dataset and schedule stay
        this run's own (a warm start, not a resume)."""
        model, encoding, _ = load_checkpoint(Path(folder), self.scenario)
        if type(encoding) is not type(self.encoding):
            raise CheckpointError(f"{folder}: its mask network is another kind than this run's (--mask-net)")
        self.model = self.provider.model = model.eval()
        self.optimizer = torch.optim.AdamW(self.model.parameters(), lr=self.config.lr, weight_decay=1e-5)

    def close(self) -> None:
        """Stop the farm; jobs still out stay in `pending` (a checkpoint keeps them)."""
        if self._farm is not None:
            self._farm.close()
            self._farm = None
