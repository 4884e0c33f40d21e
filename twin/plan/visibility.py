"""Candidate visibility by ray casting in the twin's lightweight scan model.

For every evaluation pose (a station, or a sample along a drive), build phase and arm posture,
each scanner casts three horizontal rays at the scan height towards every candidate: to its
centre and to the two edges of the part of the cylinder that returns a flagged echo. A
candidate is visible to a scanner when none of the three rays is stopped by anything standing
at that phase (printed walls, the robot's own body and arm, objects) before it reaches the
candidate, the range is within the scanner's limits, and the flagged width spans at least
``MIN_HITS`` beam spacings (the static sweep's hit rule, :mod:`twin.sweep.static`).

Flagged width: the echo amplitude model of :mod:`twin.sim.scanner` (reflectivity,
``cos(incidence) ** incidence_exponent``, ``min(1, (r_ref / range) ** range_exponent)``) must
clear the flag threshold with a margin of ``AMPLITUDE_SIGMAS`` relative-noise sigmas; on a
cylinder of radius r a beam at lateral offset y meets the surface at incidence asin(y / r).

Reflector geoms of the base world are left out of the casts (their group is moved out of the
ray mask in this Simulation's scan model only): candidates do not occlude each other here; the
static sweep of the planned world is the check that they do not.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from twin.plan.candidates import drives
from twin.sim.raycast import RAY_GROUPS, MujocoRayCaster
from twin.sim.simulation import Simulation
from twin.sweep.static import MIN_HITS, phase_plan
from twin.world import World

FloatArray = NDArray[np.float64]
AMPLITUDE_SIGMAS = 2.0  # assumption: flag kept at 2 sigma of the echo's relative noise
HIDDEN_GROUP = 5  # a geom group the scans' ray mask leaves out (twin.sim.raycast.RAY_GROUPS)
EDGE_INSET = 0.98  # edge rays 2 % inside the flagged edge (assumption: avoid grazing ties)


@dataclass(frozen=True)
class EvalPose:
    """A pose at which the requirements must hold, at one build phase."""

    name: str  # "S3" or "S3->S4#2"
    station: str | None  # station id, None for a path sample
    phase: int  # units of the first `phase` stations printed
    T_world_base: tuple[float, float, float]


@dataclass(frozen=True)
class Visibility:
    poses: tuple[EvalPose, ...]
    scanners: tuple[str, ...]
    T_base_scanner: FloatArray  # (n_scanners, 3)
    visible: NDArray[np.bool_]  # (poses, scanners, candidates): visible in every posture
    seconds: float  # everything, the Simulation's build included
    n_rays: int
    build_seconds: float = 0.0  # of which building the Simulation (~1 s, once)

    @property
    def any_scanner(self) -> NDArray[np.bool_]:
        return np.asarray(self.visible.any(axis=1))


def eval_poses(world: World, phases: str, paths: bool, path_spacing_m: float,
               order: Sequence[str] | None = None) -> list[EvalPose]:
    """Stations at their phases (:func:`twin.sweep.static.phase_plan`), then optionally drive
    samples: the drive to station j+1 is made with the units of stations 1..j printed."""
    by_id = {s.id: s for s in world.stations}
    st = [by_id[i] for i in order] if order is not None else list(world.stations)
    out = [EvalPose(st[i].id, st[i].id, k, (st[i].xy[0], st[i].xy[1], st[i].yaw_rad))
           for k, idx in phase_plan(len(st), phases) for i in idx]
    if paths:
        w = world if order is None else _reordered(world, st)
        for j, (name, a, b, yaw) in enumerate(drives(w)):
            n = max(1, math.ceil(float(np.linalg.norm(b - a)) / path_spacing_m))
            for m in range(1, n):
                p = a + (m / n) * (b - a)
                out.append(EvalPose(f"{name}#{m}", None, j, (float(p[0]), float(p[1]), yaw)))
    return out


def _reordered(world: World, stations: Sequence[object]) -> World:
    import dataclasses

    return dataclasses.replace(world, stations=tuple(stations))  # type: ignore[arg-type]


def flagged_half_width_m(world: World, range_m: FloatArray) -> FloatArray:
    """Half-width of a reflector's flagged face at each range (0 where nothing is flagged)."""
    refl = world.reflectors[0]
    im = world.scanner.intensity
    from twin.sim.scanner import AMPLITUDE_MAX

    fall = np.minimum(1.0, (im.r_ref_m / np.maximum(range_m, 1e-6)) ** im.range_exponent)
    peak = AMPLITUDE_MAX * refl.reflectivity * fall * (1.0 - AMPLITUDE_SIGMAS * im.noise_rel)
    with np.errstate(divide="ignore"):
        cos_min = np.where(peak > 0, (im.threshold / np.maximum(peak, 1e-12))
                           ** (1.0 / im.incidence_exponent), np.inf)
    sin_max = np.sqrt(np.clip(1.0 - cos_min**2, 0.0, 1.0))
    return np.where(cos_min <= 1.0, 0.5 * refl.diameter_m * sin_max, 0.0)


def posture_qpos(sim: Simulation, name: str) -> FloatArray:
    return np.asarray(sim.model.keyframe(name).qpos[sim.arm_qpos], dtype=float).copy()


def hide_reflectors(sim: Simulation) -> None:
    m = sim.scan_model
    for g in range(m.ngeom):
        if m.geom(g).name.startswith("reflector_"):
            m.geom_group[g] = HIDDEN_GROUP


def cast_visible(sim: Simulation, cand_xy: FloatArray) -> NDArray[np.bool_]:
    """(scanners, candidates) visibility at the simulation's current state."""
    ok, free = cast_rays(sim, cand_xy)
    return np.asarray(ok & free.all(axis=1))


def cast_rays(sim: Simulation, cand_xy: FloatArray
              ) -> tuple[NDArray[np.bool_], NDArray[np.bool_]]:
    """(scanners, candidates) range / width rule and (scanners, 3, candidates) ray free of
    obstacles (centre, right edge, left edge) at the simulation's current state."""
    world = sim.world
    sim.sync_scan_model()
    model, data = sim.scan_model, sim.scan_data
    cfg = world.scanner
    beam = 2.0 * math.pi / cfg.samples
    n = len(cand_xy)
    ok_all = np.zeros((len(sim.scanners), n), dtype=bool)
    free_all = np.zeros((len(sim.scanners), 3, n), dtype=bool)
    caster = MujocoRayCaster(model, data)
    for k, s in enumerate(sim.scanners):
        p = data.site_xpos[s.site_id].copy()
        d = cand_xy - p[:2]
        rng = np.hypot(d[:, 0], d[:, 1])
        half = flagged_half_width_m(world, rng)
        ang_half = np.arcsin(np.clip(half / np.maximum(rng, 1e-9), 0.0, 1.0))
        ok = ((rng >= max(cfg.range_min_m, 1e-3)) & (rng <= cfg.range_max_m)
              & (2.0 * ang_half >= MIN_HITS * beam))
        phi = np.arctan2(d[:, 1], d[:, 0])
        a = np.concatenate([phi, phi - EDGE_INSET * ang_half, phi + EDGE_INSET * ang_half])
        vec = np.stack([np.cos(a), np.sin(a), np.zeros_like(a)], axis=1)
        hits = caster.cast(p, vec, groups=RAY_GROUPS, exclude_body=s.body_id,
                           cutoff_m=cfg.range_max_m + 1.0)
        free = ~hits.hit | (hits.dist_m >= np.tile(rng - 2.0 * world.reflectors[0].diameter_m, 3))
        ok_all[k] = ok
        free_all[k] = free.reshape(3, n)
    return ok_all, free_all


def compute_visibility(world: World, cand_xy: FloatArray, poses: Sequence[EvalPose],
                       postures: Sequence[str] = ("home",), sim: Simulation | None = None,
                       order: Sequence[str] | None = None) -> Visibility:
    """Visibility of every candidate from every pose (phase-sorted: walls only grow); phase k
    = the units of the first k stations of ``order`` (default: the world's order)."""
    t0 = time.perf_counter()
    by_id = {s.id: s.unit for s in world.stations}
    units = [by_id[i] for i in order] if order is not None else [s.unit for s in world.stations]
    own = sim is None
    sim = sim or Simulation(world, threads=False)
    t_build = time.perf_counter() - t0
    try:
        hide_reflectors(sim)
        sim.reset()
        sim.walls.set_all(0)
        ext = sim.extrinsics()
        qs = [posture_qpos(sim, p) for p in postures]
        vis = np.zeros((len(poses), len(sim.scanners), len(cand_xy)), dtype=bool)
        printed = 0
        n_rays = 0
        for i in sorted(range(len(poses)), key=lambda j: poses[j].phase):
            pose = poses[i]
            while printed < pose.phase:
                sim.walls.set_layers(units[printed], None)
                printed += 1
            sim.set_base_pose(pose.T_world_base)
            v = np.ones((len(sim.scanners), len(cand_xy)), dtype=bool)
            for q in qs:
                sim.set_arm_qpos(q.tolist())
                v &= cast_visible(sim, cand_xy)
                n_rays += 3 * len(cand_xy) * len(sim.scanners)
            vis[i] = v
    finally:
        if own:
            sim.close()
    T_bs = np.array([e.T_base_scanner for e in ext], dtype=float)
    return Visibility(tuple(poses), tuple(world.robot.scanners), T_bs, vis,
                      time.perf_counter() - t0, n_rays, t_build)


def visibility_chunk(payload: dict[str, Any]) -> list[dict[str, Any]]:
    """Executor work unit (``twin.sweep.runner`` task kind ``call``): the visibility rows of
    some poses, computed in a worker from the world file (same path on every node)."""
    from twin.world import load_world

    world = load_world(str(payload["world"]))
    if payload.get("samples") is not None:  # the beam count the missions run with
        from twin.world.scanners import with_scanner_overrides

        world = with_scanner_overrides(world, {"samples": int(payload["samples"])}, {})
    poses = [EvalPose(str(n), None if s is None else str(s), int(k),
                      (float(T[0]), float(T[1]), float(T[2])))
             for n, s, k, T in payload["poses"]]
    order = payload.get("order")
    vis = compute_visibility(world, np.asarray(payload["xy"], float), poses,
                             tuple(payload["postures"]),
                             order=None if order is None else list(order))
    return [{"i": i, "vis": vis.visible[j], "n_rays": vis.n_rays if j == 0 else 0,
             "T_bs": vis.T_base_scanner}
            for j, i in enumerate(payload["index"])]


def compute_visibility_parallel(world: World, cand_xy: FloatArray, poses: Sequence[EvalPose],
                                postures: Sequence[str], backend: str, workers: int,
                                *, address: str | None = None, order: Sequence[str] | None = None,
                                samples: int | None = None) -> Visibility:
    """:func:`compute_visibility` split into pose chunks on the sweep executors (local
    process pool or Ray, :mod:`twin.sweep.executor`)."""
    from twin.sweep.executor import local_results, ray_results

    t0 = time.perf_counter()
    n_chunks = max(1, min(len(poses), 2 * workers))
    chunks = np.array_split(np.arange(len(poses)), n_chunks)
    tasks = [{"kind": "call", "run_key": f"visibility-{j}", "target":
              "twin.plan.visibility:visibility_chunk",
              "payload": {"world": world.source, "xy": np.asarray(cand_xy, float).tolist(),
                          "postures": list(postures), "index": [int(i) for i in idx],
                          "order": None if order is None else list(order),
                          "samples": samples,
                          "poses": [(poses[i].name, poses[i].station, poses[i].phase,
                                     list(poses[i].T_world_base)) for i in idx]}}
             for j, idx in enumerate(chunks) if len(idx)]
    results = (ray_results(tasks, workers, address) if backend == "ray"
               else local_results(tasks, workers))
    vis = np.zeros((len(poses), len(world.robot.scanners), len(cand_xy)), dtype=bool)
    n_rays = 0
    T_bs = np.zeros((len(world.robot.scanners), 3))
    for _, res in results:
        if res.status != "ok":
            raise RuntimeError(f"visibility chunk {res.run_key} failed: {res.error}")
        for row in res.rows:
            vis[int(row["i"])] = row["vis"]
            n_rays += int(row["n_rays"])
            T_bs = np.asarray(row["T_bs"], dtype=float)
    return Visibility(tuple(poses), tuple(world.robot.scanners), T_bs, vis,
                      time.perf_counter() - t0, n_rays)
