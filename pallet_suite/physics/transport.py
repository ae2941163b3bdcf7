"""The acceleration test of a finished pile after EUMOS 40509 (load unit rigidity, cited by EU Directive 2014/47).

The standard stands the load unit on a platform that is accelerated horizontally: the acceleration
rises to k*g within 0.05 s, dwells at least 0.3 s, then the platform stops gently. The unit passes
if its permanent deformation stays under 5 %, its elastic deformation under 10 % and no layer
shifts by more than 2 %. Its k-value is the largest k it survives (0.5 g: the usual road requirement).

The physics is the oracle's: the pile a plan builds (every placement settled by the oracle), then
every box free in one `CheckScene` (the shared boxes, options and pallet top). The platform is the
pallet top, and the pile is simulated in the platform's frame: a platform accelerating at a(t)
acts on every body as an extra uniform force -m*a(t), so the test turns the scene's gravity to
(-a(t), -g) and leaves the pallet where it is. This is exact for a platform that translates, and
the contacts keep the velocity the boxes have relative to the pallet, which a mocap platform (moved
by teleporting, without velocity for the friction to see) would not. After the pulse the
acceleration eases back to zero over RELEASE_S; the platform's gentle stop that follows loads the
pile far less than the pulse and is not simulated (the pile is left to come to rest instead).

Cost: with every box free, a pile of 40 forms one contact island, and at k = mu most of its contacts sit
at their friction limit, where MuJoCo's Newton solver spends a step updating its Hessian's factor per
contact. The scene lists the boxes in a minimum-degree order (`scene_order`), which leaves less fill-in
for those updates and changes nothing but rounding. A 3 ms step (a third fewer steps) is not safe: it
kept the case table's k-values along x, but the 24-in column of light boxes then failed 0.10 g in +x
and +y (a layer shift of 2.0 %) and 0.25 g in +y, which it passes at 2 ms.

The rest before the pulses starts under a pyramidal friction cone (`PRE_SETTLE_CONE`) and ends under
the scene's elliptic one: freed together, the boxes of a pile the oracle built settle by about 0.1 in,
which under the elliptic cone took 135 steps of a 40-box pile (a third of its test). MuJoCo's
four-edge pyramid lies inside the elliptic cone (it reaches mu along the contact frame's tangents, which
for the horizontal faces of a pile are the world's x and y, and mu/sqrt(2) between them), so the
contact forces that hold a pile at rest under the pyramid would hold it under the cone too, and a
pyramid step costs a quarter as much. The pile then settles again under the elliptic cone until it is
calm, so the pulses start from a rest of the test's own physics; a pile that does not stand after both
is rested again under the elliptic cone alone, so that verdict is the elliptic cone's. The pulses
themselves keep the elliptic cone: run under the pyramid, 11 of 37 seeded random piles (random stable
play, seeds 0-11, 10-40 boxes) failed 0.5 g that pass under the cone, and 22 k-values moved by 0.05 (20
of them down), since a box that turns or drifts off the axis sees less friction. The two-cone rest is
not the elliptic one (the pyramid's contacts are regularised differently): it differs by 0.5-1.2 mm on
the bench's 20- and 40-box piles, and of the same seeded piles 2 of 38 verdicts at 0.5 g changed (one
each way) and 5 k-values moved by 0.05 (3 up, 2 down). That is the piles' own sensitivity at k = mu: moved
by up to 0.5 mm before an elliptic rest, the 20-box pile that the elliptic rest fails in +y passed 5 times
of 5 (as it does after the two-cone rest). `tests/physics/test_transport_rest.py` checks the rest and
the k-values of two piles.

The criteria, on the pile's own measures (scenario units; boxes' x-y displacement relative to the
platform, measured from the pile at rest before the pulse):
- elastic deformation: the largest displacement of any box during the test, over the pile's height;
- permanent deformation: the largest displacement once the pile has come to rest, over its height;
- layer shift: the largest permanent slide of a box on what it rests on (its displacement less the
  mean displacement of its supporters; a floor box against the platform), along the test direction,
  over the pile footprint's length in that direction.
"""
from __future__ import annotations

import time
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass, replace

import mujoco
import numpy as np

from pallet_suite.errors import PalletError
from pallet_suite.pallet import PalletState, PlacedBox
from pallet_suite.physics.measure import PileMeasure
from pallet_suite.physics.oracle import SCENES_KEPT, CheckScene, StabilityOracle, Verdict, commit
from pallet_suite.physics.scene import GRAVITY, TIMESTEP
from pallet_suite.scenario import TRANSPORT_K, Noise, Scenario

RISE_S, DWELL_S, RELEASE_S = 0.05, 0.3, 0.1
# After the pulse the pile is left to come to rest: 0.3 s at most left a 24-in column of light boxes
# still rocking back at 0.25 g (its permanent lean read 0.05 g low); 0.5 s lets it settle. A pile the
# pulse did not move is calm at once after the release, so the rest ends at its second calm check
# (20 ms) instead of a fixed 0.1 s: a fifth of a passing pulse's steps.
REST_MIN_S, REST_MAX_S = 0.0, 0.5
PRE_SETTLE_MAX_S = 0.5                     # before it: the pile, every box free, settled to rest
PRE_SETTLE_CONE = mujoco.mjtCone.mjCONE_PYRAMIDAL  # the cone the rest starts under (module docstring)
CHECK_EVERY = 5                            # steps between measurements (10 ms)
ELASTIC_LIMIT, PERMANENT_LIMIT, LAYER_SHIFT_LIMIT = 0.10, 0.05, 0.02
K_MAX, K_STEP = TRANSPORT_K.high, 0.05     # the k-value's range and resolution, in g
DIRECTIONS = {"+x": (1.0, 0.0), "-x": (-1.0, 0.0), "+y": (0.0, 1.0), "-y": (0.0, -1.0)}
AXES = {"x": ("+x", "-x"), "y": ("+y", "-y"), "both": ("+x", "-x", "+y", "-y")}
# The end reason of an episode that placed every box but whose pile fails the scenario's transport test.
TRANSPORT_UNSAFE = "transport_unsafe"


def platform_acceleration(t: float) -> float:
    """The platform's acceleration at time `t` of the pulse, as a fraction of k*g: a linear rise over RISE_S,
    a dwell of DWELL_S, a linear release over RELEASE_S, then none."""
    if t < RISE_S:
        return t / RISE_S
    if t < RISE_S + DWELL_S:
        return 1.0
    return max(0.0, 1.0 - (t - RISE_S - DWELL_S) / RELEASE_S)


@dataclass(frozen=True)
class DirectionResult:
    """The pile's response to one pulse of k*g in one direction; displacements in scenario units, tilts in degrees."""

    direction: str
    k: float
    peak_displacement: np.ndarray       # per box, the largest during the test
    permanent_displacement: np.ndarray  # per box, at rest afterwards
    peak_tilt_deg: np.ndarray
    permanent_tilt_deg: np.ndarray
    layer_shift: np.ndarray             # per box, its permanent slide on its supporters along the direction
    elastic: float                      # fractions, as the criteria define them (module docstring)
    permanent: float
    layer_shift_max: float
    displaced: tuple[int, ...]          # boxes left out of place: moved PERMANENT_LIMIT of the height, or shifted
    poses: np.ndarray                   # (boxes, 8) poses at the end, in the platform's frame
    completed: bool                     # False: stopped once the elastic limit was crossed (fails anyway)

    @property
    def failed(self) -> list[str]:
        """The criteria this pulse broke: "elastic", "permanent", "layer_shift"."""
        limits = (("elastic", self.elastic, ELASTIC_LIMIT), ("permanent", self.permanent, PERMANENT_LIMIT),
                  ("layer_shift", self.layer_shift_max, LAYER_SHIFT_LIMIT))
        return [name for name, value, limit in limits if value >= limit]

    @property
    def passed(self) -> bool:
        return not self.failed

    def as_dict(self) -> dict:
        def rounded(values: np.ndarray, digits: int) -> list[float]:
            return [round(float(v), digits) for v in values]

        return {"direction": self.direction, "k": self.k, "passed": self.passed, "failed": self.failed,
                "elastic": round(self.elastic, 5), "permanent": round(self.permanent, 5),
                "layer_shift": round(self.layer_shift_max, 5), "displaced": list(self.displaced),
                "completed": self.completed,
                "boxes": [{"index": i, "peak_displacement": p, "permanent_displacement": q, "peak_tilt_deg": a,
                           "permanent_tilt_deg": b, "layer_shift": s} for i, (p, q, a, b, s) in enumerate(zip(
                               rounded(self.peak_displacement, 4), rounded(self.permanent_displacement, 4),
                               rounded(self.peak_tilt_deg, 3), rounded(self.permanent_tilt_deg, 3),
                               rounded(self.layer_shift, 5)))]}


@dataclass(frozen=True)
class TransportResult:
    """One k in every direction asked for: the pile passes if it passes in each."""

    k: float
    directions: tuple[DirectionResult, ...]

    @property
    def passed(self) -> bool:
        return all(d.passed for d in self.directions)

    @property
    def displaced(self) -> list[int]:
        """Pile indices of the boxes some pulse left out of place."""
        return sorted({i for d in self.directions for i in d.displaced})

    @property
    def worst(self) -> DirectionResult:
        """The direction that left the largest permanent deformation."""
        return max(self.directions, key=lambda d: d.permanent)

    def as_dict(self) -> dict:
        return {"k": self.k, "passed": self.passed, "displaced": self.displaced,
                "directions": [d.as_dict() for d in self.directions]}


class TransportTest:
    """The acceleration test of one pile: every box free in one compiled scene, reset to the rested pile per pulse.

    `state` is a pile settled by the oracle (e.g. `pallet_suite.simulate.build_state`); PalletError if it
    is empty or does not stand once every box is simulated together.
    """

    def __init__(self, state: PalletState) -> None:
        if not state.placed:
            raise PalletError("the pile is empty: there is nothing to test")
        self.state = state
        self.order = scene_order(state)
        self.scene = _pile_scene(state, self.order)
        scenario = state.scenario
        self.rows = len(state.placed)
        cells = np.array([p.cell for p in state.placed]), np.array([p.extent for p in state.placed])
        self.height = float((cells[0][:, 2] + cells[1][:, 2]).max() * scenario.resolution)
        self.footprint = ((cells[0] + cells[1])[:, :2].max(axis=0) - cells[0][:, :2].min(axis=0)) * scenario.resolution
        self.rested = self._rest_pile()

    def rested_state(self) -> PalletState:
        """The pile as the test starts it: every box free, at rest."""
        state = self.state.copy()
        state.poses = self.rested.copy()
        return state

    def _in_pile_order(self, per_row: np.ndarray) -> np.ndarray:
        """An array over the scene's rows (`self.order`) reindexed by pile index."""
        out = np.empty_like(per_row)
        out[self.order] = per_row
        return out

    def _start(self, pose: np.ndarray) -> None:
        """Reset the scene to the pile at `pose` (pile order, 8 numbers a box), gravity straight down."""
        scene, pose = self.scene, pose[self.order]
        scene.rest(pose[-1, :7])
        scene.data.qpos[scene.qpos_index[:-1]] = pose[:-1, :7]
        scene.data.qpos[scene.crush_adr] = pose[:, 7]
        scene.model.opt.gravity[:] = (0.0, 0.0, -GRAVITY)

    def _poses(self) -> np.ndarray:
        """The simulated poses now, in pile order."""
        scene, pose = self.scene, np.zeros((self.rows, 8))
        pose[:, :7] = scene.data.qpos[scene.qpos_index]
        pose[:, 7] = scene.data.qpos[scene.crush_adr]
        return self._in_pile_order(pose)

    def _measure(self, reference: np.ndarray) -> PileMeasure:
        """The pile measure over the scene's rows against `reference` (pile order)."""
        scene = self.scene
        return PileMeasure(scene.body_ids, scene.crush_adr, scene.heights, scene.support_rows, self.state.scenario,
                           reference[self.order])

    def _settle(self, min_s: float, max_s: float, watch: Callable[[], None] = lambda: None) -> None:
        """Step until every box is calm on two checks running (at least `min_s`, at most `max_s`), as the
        oracle's settle does, calling `watch` after every check."""
        calm, step = 0, 0
        while step < int(round(max_s / TIMESTEP)) and calm < 2:
            mujoco.mj_step(self.scene.model, self.scene.data, nstep=CHECK_EVERY)
            step += CHECK_EVERY
            watch()
            if step >= int(round(min_s / TIMESTEP)):
                calm = calm + 1 if self.scene.calm() else 0

    def _rest_pile(self) -> np.ndarray:
        """The pile's poses at rest with every box free; PalletError if it does not stand that way.

        The rest starts under PRE_SETTLE_CONE and ends under the scene's cone (module docstring); a pile that
        does not stand after that is rested again under the scene's cone alone, which gives the verdict."""
        cone = self.scene.model.opt.cone
        for cones in ((PRE_SETTLE_CONE, cone), (cone,)):
            reason = self._rest_under(cones)
            if reason is None:
                break
        if reason is not None:
            raise PalletError(f"the pile does not stand with every box simulated ({reason} over its limit): "
                              f"there is nothing to test")
        return self._poses()

    def _rest_under(self, cones: tuple[int, ...]) -> str | None:
        """Reset to the pile as the oracle left it and settle it to calm under each friction cone in turn
        (the first settle at least the oracle's minimum time), ending under the last; the reason the pile
        then fails the oracle's drift, tilt and sink limits against its oracle poses, None if it stands."""
        model = self.scene.model
        self._start(self.state.poses)
        for index, cone in enumerate(cones):
            model.opt.cone = cone
            self._settle(self.scene.settle.min_time if index == 0 else 0.0, PRE_SETTLE_MAX_S)
        *_, reason = self._measure(self.state.poses)(self.scene.data)
        return reason

    def pulse(self, k: float, direction: str, early_exit: bool = False) -> DirectionResult:
        """One pulse of `k`*g in `direction` ("+x", "-x", "+y", "-y"); with `early_exit`, stop once the elastic
        limit is crossed (the verdict is then known: fail)."""
        if not 0 < k <= K_MAX:
            raise PalletError(f"k must be in (0, {K_MAX:g}] g, got {k!r}")
        scene, model, data = self.scene, self.scene.model, self.scene.data
        unit = np.array(DIRECTIONS[direction])
        self._start(self.rested)
        measure = self._measure(self.rested)
        peak, peak_tilt = np.zeros(self.rows), np.zeros(self.rows)

        def watch() -> None:
            drift, tilt, _ = measure.per_box(data)
            np.maximum(peak, drift, out=peak)
            np.maximum(peak_tilt, tilt, out=peak_tilt)

        completed = True
        for step in range(1, int(round((RISE_S + DWELL_S + RELEASE_S) / TIMESTEP)) + 1):
            # The platform accelerates along +unit: in its frame every body feels -m * a.
            model.opt.gravity[:2] = -k * GRAVITY * platform_acceleration((step - 1) * TIMESTEP) * unit
            mujoco.mj_step(model, data)
            if step % CHECK_EVERY == 0:
                watch()
                if early_exit and peak.max() >= ELASTIC_LIMIT * self.height:
                    completed = False
                    break
        model.opt.gravity[:2] = 0.0
        if completed:
            self._settle(REST_MIN_S, REST_MAX_S, watch)
        drift, tilt, _ = measure.per_box(data)
        moved = ((data.xpos[scene.body_ids][:, :2] - self.rested[self.order, :2]) @ unit
                 / self.state.scenario.metres_per_unit)
        under = np.array([np.mean([moved[s] if s >= 0 else 0.0 for s in rows]) if rows else 0.0
                          for rows in scene.support_rows])
        shift = np.abs(moved - under) / self.footprint[0 if unit[0] else 1]
        peak, drift, peak_tilt, tilt, shift = (self._in_pile_order(a) for a in (peak, drift, peak_tilt, tilt, shift))
        displaced = np.flatnonzero((drift >= PERMANENT_LIMIT * self.height) | (shift >= LAYER_SHIFT_LIMIT))
        return DirectionResult(direction, k, peak, drift, peak_tilt, tilt, shift, float(peak.max() / self.height),
                               float(drift.max() / self.height), float(shift.max()),
                               tuple(int(i) for i in displaced), self._poses(), completed)

    def run(self, k: float, axis: str = "both", early_exit: bool = False) -> TransportResult:
        """The test at `k` in each direction of `axis` ("x": +x and -x, "y", or "both").

        With `early_exit` only the verdict is wanted: each pulse stops once it crosses the elastic limit,
        and no direction is tried after the first that fails (the result then holds fewer directions).
        """
        directions: list[DirectionResult] = []
        for direction in AXES[axis]:
            directions.append(self.pulse(k, direction, early_exit))
            if early_exit and not directions[-1].passed:
                break
        return TransportResult(k, tuple(directions))

    def k_value(self, axis: str = "both") -> tuple[float, TransportResult | None, TransportResult | None]:
        """(k-value, the test at it, the test at the next K_STEP up): the largest multiple of K_STEP up to
        K_MAX the pile passes, by bisection (assuming a pile that fails at some k fails above it).
        A k-value of 0 has no passing test; one of K_MAX has no failing one."""
        low, high = 0, int(round(K_MAX / K_STEP)) + 1
        results: dict[int, TransportResult] = {}
        while high - low > 1:
            mid = (low + high) // 2
            results[mid] = self.run(mid * K_STEP, axis, early_exit=True)
            low, high = (mid, high) if results[mid].passed else (low, mid)
        return round(low * K_STEP, 10), results.get(low), results.get(high)


def scene_order(state: PalletState) -> np.ndarray:
    """Pile indices in the order the transport scene lists the boxes: a minimum-degree order of the graph of
    boxes that touch (their cells' closed extents meet), the box to eliminate first listed last. That box
    takes the scene's new-box row, whose supporters the scene finds among the others, so it is one that no
    box rests on (the last placed qualifies): a supporter there would be missing from the boxes above it.

    The order changes no physics, only the cost of a step: the Newton solver factorises its Hessian from the
    last degree of freedom up, and with every box in one contact island most of a step is rank-one updates of
    that factor for the contacts at their friction limit, whose cost grows with its fill-in. A 40-box pile in
    placement order took about a quarter longer a step than in this order.
    """
    low = np.array([p.cell for p in state.placed])
    high = low + np.array([p.extent for p in state.placed])
    touching = np.all((low[:, None, :] <= high[None, :, :]) & (low[None, :, :] <= high[:, None, :]), axis=2)
    neighbours = [set(np.flatnonzero(row)) - {i} for i, row in enumerate(touching)]
    resting_on = ((low[None, :, 2] == high[:, None, 2]) & np.all((low[None, :, :2] < high[:, None, :2])
                                                                  & (low[:, None, :2] < high[None, :, :2]), axis=2))
    left, eliminated = set(range(len(neighbours))), []
    while left:
        eligible = left if eliminated else {i for i in left if not resting_on[i].any()}
        box = min(eligible, key=lambda i: (len(neighbours[i] & left), -i))  # ties: the latest placed
        joined = neighbours[box] & left
        for other in joined:
            neighbours[other] |= joined - {other}
        left.remove(box)
        eliminated.append(box)
    return np.array(eliminated[::-1], dtype=int)


def _pile_scene(state: PalletState, order: np.ndarray) -> CheckScene:
    """A CheckScene with every box of `state` free, listed in `order` (pile indices): the last of them takes
    the new box's place (row -1)."""
    rest, bottom_up = PalletState(state.scenario), sorted(int(i) for i in order[:-1])
    bottom_up.sort(key=lambda i: state.placed[i].cell[2])  # added as a pile is built, so its heightmap holds
    for index in bottom_up:
        rest.add(state.placed[index], state.poses[index])
    position = {index: row for row, index in enumerate(bottom_up)}
    return CheckScene(rest, state.placed[order[-1]], [position[int(i)] for i in order[:-1]], [])


_VERDICTS: OrderedDict[tuple, dict] = OrderedDict()


def pallet_verdict(state: PalletState, k: float, axis: str = "both") -> dict:
    """A finished pallet's transport verdict at `k` g, for the metrics of eval and deploy: {"k", "passed",
    "failed" (the first failing direction's broken criteria), "direction" (that direction), "reason",
    "seconds" (wall time of the test: it runs once per pallet)}.

    Only the verdict is wanted, so the test stops at the first failing direction (`TransportTest.run`'s
    early exit). A pallet with no box, or whose pile does not stand once every box is simulated, is not
    transport-safe: "passed" False with the reason. The last few verdicts are kept by pile: the env and
    the placement loop both judge a finished pallet, and a transport-aware planner that placed it exactly
    (no execution noise) has tested that pile already, so each pile is tested once.
    """
    # the scenario is part of the key: its friction and crush decide the verdict on the same poses
    key = (state.scenario, tuple(state.placed), state.poses.tobytes(), k, axis)
    verdict = _VERDICTS.pop(key, None) or _judge_pallet(state, k, axis)
    _VERDICTS[key] = verdict
    if len(_VERDICTS) > SCENES_KEPT:
        _VERDICTS.popitem(last=False)
    return {**verdict, "failed": list(verdict["failed"])}


def _judge_pallet(state: PalletState, k: float, axis: str) -> dict:
    """`pallet_verdict` without its memory."""
    start = time.perf_counter()
    try:
        result = TransportTest(state).run(k, axis, early_exit=True)
    except PalletError as exc:
        return {"k": k, "passed": False, "failed": [], "direction": None, "reason": str(exc),
                "seconds": time.perf_counter() - start}
    failing = next((d for d in result.directions if not d.passed), None)
    return {"k": k, "passed": result.passed, "failed": failing.failed if failing else [],
            "direction": failing.direction if failing else None, "reason": None,
            "seconds": time.perf_counter() - start}


class TransportOracle(StabilityOracle):
    """The stability oracle of a scenario with `transport: {k}`: a placement holds only if it is stable and the
    pile with it, dropped exactly, still passes the transport test at k (`pallet_verdict`); otherwise its
    verdict is unstable with reason "transport".

    The test is dear next to a gravity check, so it runs only on placements that hold under gravity, once
    per pile and placement however many noisy samples judge it; a planner that drops its best candidates
    in turn (`pallet_suite.planners.verify`) thus tests transport on the stable ones, best first, until
    one passes.
    """

    def __init__(self, scenario: Scenario) -> None:
        if scenario.transport_k is None:
            raise PalletError(f"scenario {scenario.name!r} names no transport test (transport: {{k: ...}})")
        super().__init__(scenario)
        self.k = scenario.transport_k
        self._safe: OrderedDict[tuple, bool] = OrderedDict()

    def judge(self, state: PalletState, placed: PlacedBox, rng: np.random.Generator | None = None,
              noise: Noise | None = None) -> Verdict:
        verdict = super().judge(state, placed, rng, noise)
        if verdict.stable and not self.transport_safe(state, placed):
            return replace(verdict, stable=False, reason="transport")
        return verdict

    def transport_safe(self, state: PalletState, placed: PlacedBox) -> bool:
        """Whether the pile with `placed` dropped exactly on `state` stands and passes the test at k."""
        key = (tuple(state.placed), state.poses.tobytes(), placed)
        safe = self._safe.pop(key, None)
        if safe is None:
            exact = super().judge(state, placed)
            pile = state.copy()
            if exact.stable:
                commit(pile, placed, exact)
            safe = exact.stable and pallet_verdict(pile, self.k)["passed"]
        self._safe[key] = safe
        if len(self._safe) > SCENES_KEPT:
            self._safe.popitem(last=False)
        return safe
