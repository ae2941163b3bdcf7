"""The labelling farm: many maps labelled in parallel by a process pool (default) or Ray actors.

Jobs travel as records (rebuildable pallet states), each worker builds its Labeller once and keeps
it, and results come back keyed by the record's index. A worker that dies takes its unfinished jobs
with it; the farm restarts the workers and resubmits exactly the jobs without a result, so no label
is lost or produced twice. Labels depend only on (state, box, orientation, seed, config), so every
backend and worker count gives the same maps.
"""
from __future__ import annotations

from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from typing import Callable, Iterator, Sequence

import numpy as np

from pallet_suite.errors import PalletError
from pallet_suite.labelling.dataset import Record
from pallet_suite.labelling.labeller import LabelConfig, Labeller, shortcuts
from pallet_suite.processes import context, die_with_parent
from pallet_suite.scenario import Scenario

BACKENDS = ("pool", "ray")


class FarmError(PalletError):
    """The farm could not finish: a job kept crashing its worker, or the backend is unavailable."""


@dataclass(frozen=True)
class Labelled:
    """A finished job: the record's index, its map and how many simulations it took."""

    index: int
    label: np.ndarray
    sims: int


# ---- the work one worker does (module level so that both backends can ship it) ---------------
_WORKER: Labeller | None = None


def _init_worker(scenario: Scenario, config: LabelConfig) -> None:
    global _WORKER
    _WORKER = Labeller.for_scenario(scenario, config)


def _init_pool_worker(scenario: Scenario, config: LabelConfig) -> None:
    # Ray manages its actors' lifetime itself; pool workers must not outlive the farm's process.
    die_with_parent()
    _init_worker(scenario, config)


def _label_record(record: Record) -> Labelled:
    query = record.query
    result = _WORKER.label(query.state, query.box, query.orientation, query.seed)
    return Labelled(record.index, result.feasible, result.sims)


def _cost(record: Record) -> int:
    query = record.query
    return int(shortcuts(query.state, query.box, query.orientation).to_simulate.sum())


class LabelFarm:
    """Labels records with `workers` processes on `backend`; use as a context manager."""

    def __init__(self, scenario: Scenario, workers: int = 1, backend: str = "pool",
                 config: LabelConfig = LabelConfig(), max_retries: int = 3) -> None:
        if backend not in BACKENDS:
            raise FarmError(f"unknown label backend '{backend}' (known: {', '.join(BACKENDS)})")
        if workers < 1:
            raise FarmError(f"workers must be at least 1, got {workers}")
        self.scenario, self.workers, self.backend = scenario, workers, backend
        self.config, self.max_retries = config, max_retries
        self.restarts = 0
        self._pool: ProcessPoolExecutor | None = None
        self._ray_actors: list | None = None

    # ---- public ---------------------------------------------------------------------------
    def run(self, records: Sequence[Record], on_result: Callable[[Labelled], None] | None = None) -> list[Labelled]:
        """Label every record; results in the records' order. `on_result` sees each as it lands."""
        results: dict[int, Labelled] = {}
        for item in self.imap(records):
            results[item.index] = item
            if on_result is not None:
                on_result(item)
        return [results[r.index] for r in records]

    def imap(self, records: Sequence[Record]) -> Iterator[Labelled]:
        """Yield each record's result once, in completion order."""
        indices = [r.index for r in records]
        if len(set(indices)) != len(indices):
            raise FarmError("records passed to the farm must have distinct indices")
        # Longest jobs first (cells needing physics), so no worker is left with a long map at the end.
        records = sorted(records, key=_cost, reverse=True)
        if self.backend == "ray":
            yield from self._imap_ray(records)
        else:
            yield from self._imap_pool(records)

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(cancel_futures=True)
            self._pool = None
        if self._ray_actors is not None:
            import ray

            for actor in self._ray_actors:
                ray.kill(actor)
            self._ray_actors = None

    def __enter__(self) -> "LabelFarm":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # ---- process pool -----------------------------------------------------------------------
    def _start_pool(self) -> ProcessPoolExecutor:
        if self._pool is None:
            self._pool = ProcessPoolExecutor(self.workers, mp_context=context(), initializer=_init_pool_worker,
                                             initargs=(self.scenario, self.config))
        return self._pool

    def _imap_pool(self, records: Sequence[Record]) -> Iterator[Labelled]:
        todo = {r.index: r for r in records}
        crashes = {i: 0 for i in todo}
        while todo:
            pool = self._start_pool()
            futures: dict[Future, int] = {pool.submit(_label_record, r): i for i, r in todo.items()}
            broken = False
            while futures:
                done, _ = wait(futures, return_when=FIRST_COMPLETED)
                for future in done:
                    index = futures.pop(future)
                    try:
                        item = future.result()
                    except BrokenProcessPool:
                        broken = True
                        crashes[index] += 1
                        if crashes[index] > self.max_retries:
                            self.close()
                            raise FarmError(f"record {index} was lost to a worker crash {crashes[index]} times") from None
                        continue
                    del todo[index]
                    yield item
            if broken:
                # Every unfinished job of a broken pool fails with it; start fresh workers for the rest.
                self._pool.shutdown(cancel_futures=True)
                self._pool = None
                self.restarts += 1

    # ---- Ray ----------------------------------------------------------------------------------
    def _start_ray(self) -> list:
        if self._ray_actors is None:
            try:
                import ray
            except ImportError:
                raise FarmError("the ray backend needs Ray: pip install 'pallet_suite[ray]'") from None
            if not ray.is_initialized():
                ray.init(num_cpus=self.workers, include_dashboard=False, log_to_driver=False)
            actor = ray.remote(num_cpus=1, max_restarts=self.max_retries, max_task_retries=self.max_retries)(_RayWorker)
            self._ray_actors = [actor.remote(self.scenario, self.config) for _ in range(self.workers)]
        return self._ray_actors

    def _imap_ray(self, records: Sequence[Record]) -> Iterator[Labelled]:
        import ray

        actors = self._start_ray()
        queue = list(records)
        running: dict = {}
        idle = list(range(len(actors)))
        while queue or running:
            while queue and idle:
                slot = idle.pop()
                running[actors[slot].label.remote(queue.pop(0))] = slot
            done, _ = ray.wait(list(running), num_returns=1)
            slot = running.pop(done[0])
            idle.append(slot)
            try:
                yield ray.get(done[0])
            except ray.exceptions.RayActorError as exc:
                self.close()
                raise FarmError(f"a Ray labelling worker died more than {self.max_retries} times: {exc}") from None


class _RayWorker:
    """A Ray actor holding one Labeller (Ray restarts it and retries its task if it dies)."""

    def __init__(self, scenario: Scenario, config: LabelConfig) -> None:
        _init_worker(scenario, config)

    def label(self, record: Record) -> Labelled:
        return _label_record(record)
