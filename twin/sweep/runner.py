"""One run inside a worker process: build the point's World, its map, evaluate, return rows.

:func:`run_task` is the function every backend executes (a process-pool worker or a Ray task);
it never raises: an exception becomes a ``failed`` result carrying its error, so one bad run does
not stop a sweep. All randomness comes from ``numpy.random.SeedSequence(int(run_key, 16))``
(the run key hashes the parameters and the seed): streams are spawned by fixed keys (survey,
scans, mission), so a run gives the same rows in any process, on any backend, in any order.

A worker keeps the most recent Simulation (keyed by the variant's world document without the
station order, which does not change the model), so seeds of one point and station orders of
one layout skip the ~1 s model build. The task's ``cast_threads`` (sized by the executor,
:func:`twin.sweep.executor.cast_threads`) says whether its scanners cast on a thread pool:
only when one worker has the cores to itself; several workers cast on one thread each, so
processes times threads never oversubscribe the cores. The run's info records the figure.
"""

from __future__ import annotations

import importlib
import os
import socket
import time
import traceback
import warnings
from collections import OrderedDict
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from twin.sweep.payload import localize_model
from twin.sweep.variants import build_world, digest, world_document

if TYPE_CHECKING:
    from twin.mission.results import MissionResult

SURVEY_STREAM = 1
MISSION_STREAM = 3
_SIM_CACHE_SIZE = 1
_SIM_CACHE: OrderedDict[str, Any] = OrderedDict()


@dataclass(frozen=True)
class RunResult:
    run_key: str
    status: str  # "ok" | "failed"
    error: str | None
    started: float  # unix time
    finished: float
    wall_s: float
    rows: tuple[dict[str, Any], ...] = ()
    info: dict[str, Any] = field(default_factory=dict)
    worker: str = ""


def seed_sequence(run_key: str) -> np.random.SeedSequence:
    return np.random.SeedSequence(int(run_key, 16))


def _simulation(doc: dict[str, Any], world: Any, threads: int) -> Any:
    from twin.sim.simulation import Simulation

    key = digest({k: v for k, v in doc.items() if k != "stations"}
                 | {"stations": sorted(doc.get("stations") or [], key=lambda s: str(s["id"]))}
                 | {"cast_threads": threads > 1})
    sim = _SIM_CACHE.get(key)
    if sim is None:
        while len(_SIM_CACHE) >= _SIM_CACHE_SIZE:
            _, old = _SIM_CACHE.popitem(last=False)
            old.close()
        sim = Simulation(world, threads=threads > 1)
        _SIM_CACHE[key] = sim
    _SIM_CACHE.move_to_end(key)
    return sim


def landmarks_for(world: Any, map_source: str, ss: np.random.SeedSequence
                  ) -> tuple[Any, dict[str, Any]]:
    """The map the robot localizes against, and map quality figures for the run's info."""
    from twin.core.landmarks import LandmarkMap
    from twin.core.mapping import build_map
    from twin.core.survey import simulate_survey

    ids = tuple(r.id for r in world.reflectors)
    truth = np.array([r.xy for r in world.reflectors], dtype=float)
    diam = np.array([r.diameter_m for r in world.reflectors], dtype=float)
    if map_source == "truth":
        return LandmarkMap(ids, truth.copy(), diam), {}
    sv = world.survey
    rng = np.random.default_rng(np.random.SeedSequence(ss.entropy, spawn_key=(SURVEY_STREAM,)))
    survey = simulate_survey(ids, truth, rng, gauge=sv.gauge, sigma_m=sv.sigma_m,
                             sigma_rel=sv.sigma_rel, max_range_m=sv.max_range_m, pairs=sv.pairs,
                             source=world.source)
    result = build_map(survey, {r.id: r.side for r in world.reflectors if r.side != 0},
                       source=world.source)
    err0 = np.hypot(*(result.initial_xy_m - truth).T)
    err1 = np.hypot(*(result.optimized_xy_m - truth).T)
    info = {"map_error_initial_mean_m": float(err0.mean()),
            "map_error_optimized_mean_m": float(err1.mean())}
    if map_source == "initial":
        return LandmarkMap(ids, result.initial_xy_m.copy(), diam), info
    return LandmarkMap(ids, result.optimized_xy_m.copy(), diam, result.cov_xy.copy()), info


def _static(task: dict[str, Any], world: Any, doc: dict[str, Any]) -> tuple[list, dict]:
    from twin.sweep.static import evaluate_static

    params = task["params"]
    ss = seed_sequence(task["run_key"])
    landmarks, info = landmarks_for(world, params["map_source"], ss)
    threads = _threads(task)
    sim = _simulation(doc, world, threads)
    rows = evaluate_static(sim, world, landmarks, ss, params["phases"])
    return [r.as_dict() for r in rows], info | {"cast_threads": sim.cast_threads}


def _threads(task: dict[str, Any]) -> int:
    return max(1, int(task.get("cast_threads", 1)))



def _num(v: float) -> float | None:
    return float(v) if np.isfinite(v) else None


def mission_rows(result: MissionResult, world: Any) -> list[dict[str, Any]]:
    """MissionResult.stations -> rows of the static format. ``phase`` = stations visited
    before (what may stand on arrival; skipped stations print nothing). ``gdop_used`` and
    ``residual_m`` are the repeated measurement's; the visible-set geometry of the static mode
    (true visible set, its GDOP and CRLB) needs the truth and stays empty."""
    from twin.sweep.static import StationPhaseRow

    order = {s.id: i for i, s in enumerate(world.stations)}
    rows = []
    for k, st in enumerate(result.stations):
        rows.append(StationPhaseRow(
            station=st.id, station_index=order.get(st.id, k), phase=k,
            n_visible=int(st.n_visible), visible_ids=None, n_matched=int(st.n_matched),
            matched_ids=",".join(st.used), n_wrong=None, n_detections=int(st.n_detections),
            pos_error_m=_num(st.pos_error_m),
            heading_error_rad=_num(abs(float(st.yaw_error_rad))),
            status=st.status, gdop_used=_num(st.gdop), gdop_visible=None,
            crlb_pos_sigma_m=None, residual_m=_num(st.residual_m), printed=bool(st.printed),
            skip_reason=st.skip_reason or None).as_dict())
    return rows


def _mission(task: dict[str, Any], world: Any) -> tuple[list, dict]:
    from twin.mission.config import MissionConfig, with_overrides
    from twin.mission.loop import mission_world, run_mission
    from twin.sim.simulation import Simulation

    params = task["params"]
    ss = seed_sequence(task["run_key"])
    landmarks, info = landmarks_for(world, params["map_source"], ss)
    seed = int(np.random.SeedSequence(ss.entropy, spawn_key=(MISSION_STREAM,))
               .generate_state(1)[0])
    cfg = with_overrides(MissionConfig(), params.get("mission", {}))
    with Simulation(mission_world(world, cfg), threads=_threads(task) > 1) as sim:
        result = run_mission(world, landmarks, cfg, seed, progress=False, sim=sim)
        threads = sim.cast_threads
    return mission_rows(result, world), info | {"cast_threads": threads}


def run_task(task: dict[str, Any]) -> RunResult:
    """Execute one run (``task["kind"] == "run"``), nothing (``"noop"``, the benchmark) or
    ``"call"``: ``task["target"]`` ("module:function") applied to ``task["payload"]``, its
    list of rows returned (the layout planner's visibility chunks)."""
    from twin.tools.threads import limit_blas_threads

    limit_blas_threads()  # a worker process: one BLAS thread (twin.tools.threads)
    started = time.time()
    t0 = time.perf_counter()
    worker = f"{socket.gethostname()}:{os.getpid()}"
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            rows, info = _execute(task)
        status, error = "ok", None
        if caught:  # kept out of the progress bar; counted in the run's info
            info = {**info, "warnings": len(caught),
                    "first_warning": f"{caught[0].category.__name__}: {caught[0].message}"}
    except Exception as exc:  # recorded, the sweep goes on
        rows, info, status = [], {}, "failed"
        tb = traceback.extract_tb(exc.__traceback__)
        where = f" at {tb[-1].filename.rsplit('/', 1)[-1]}:{tb[-1].lineno}" if tb else ""
        error = f"{type(exc).__name__}: {exc}{where}"
    finished = time.time()
    return RunResult(task["run_key"], status, error, started, finished,
                     time.perf_counter() - t0, tuple(rows), info, worker)


def _execute(task: dict[str, Any]) -> tuple[list, dict]:
    if task.get("kind") == "noop":
        return [], {}
    if task.get("kind") == "call":  # another tool's work unit on the same executors (twin.plan)
        mod, fn = str(task["target"]).split(":")
        return getattr(importlib.import_module(mod), fn)(task["payload"]), {}
    params = task["params"]
    if params["layout"].get("inject_failure"):
        raise RuntimeError(f"injected failure (layout {params['layout']['name']!r} has "
                           "inject_failure: true)")
    base = task["base_doc"]
    if "model_files" in task:  # carried by the task (Ray): no repository on this node
        base = localize_model(base, task["model_files"])
    doc = world_document(base, params)
    world = build_world(doc, task["base_world"])
    if params["mode"] == "mission":
        return _mission(task, world)
    return _static(task, world, doc)
