"""One draw of the paper's experiment (Sec. 5, Table 3): survey the world's reflectors, build
the initial map (Eqs. 2-3) and the optimized map, run the same mission once per map on the same
seed (identical noise streams) and compare the station errors.

:func:`run_compare` writes DIR/map.yaml, DIR/initial/, DIR/optimized/ (through the mission
runner it is given) and DIR/summary.json, and returns a :class:`CompareResult`. The runner is
passed in (``run_map(name, landmarks, out_dir) -> MissionResult``): the CLI's carries the
video and bag recorders, a draw of ``--runs`` a plain one.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from twin.core.landmarks import LandmarkMap
    from twin.core.mapping import MapResult
    from twin.mission.results import MissionResult
    from twin.world import World

MAPS = ("initial", "optimized")
# (map name, LandmarkMap, out dir) -> MissionResult
#: (map name, the map, its output directory, the survey result it came from) -> the mission
MapRunner = Callable[[str, "LandmarkMap", Path, "MapResult"], "MissionResult"]


@dataclass(frozen=True)
class MapStats:
    """Station errors of one mission (the measured stations, :meth:`MissionResult.error_stats`)."""

    mean_error_m: float | None
    rms_error_m: float | None
    max_error_m: float | None
    n_printed: int
    n_skipped: int
    n_print_failed: int
    # the map's mean reflector position error against the world's truth: the survey's luck
    # that the station errors inherit (None where the truth is not known)
    map_error_m: float | None = None

    @classmethod
    def of(cls, result: MissionResult, map_error_m: float | None = None) -> MapStats:
        st = {k: (v if math.isfinite(v) else None) for k, v in result.error_stats().items()}
        return cls(st["mean_error_m"], st["rms_error_m"], st["max_error_m"], result.n_printed,
                   result.n_skipped, result.n_print_failed, map_error_m)

    def as_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)


@dataclass(frozen=True)
class CompareResult:
    world: str
    seed: int
    survey_sigma_m: float
    initial: MapStats
    optimized: MapStats
    reduction_pct: float | None  # 100 (1 - optimized mean / initial mean)
    missions: dict[str, MissionResult]  # map name -> MissionResult

    def summary(self) -> dict[str, Any]:
        """DIR/summary.json of the draw."""
        return {"world": self.world, "seed": self.seed, "survey_sigma_m": self.survey_sigma_m,
                "initial": self.initial.as_dict(), "optimized": self.optimized.as_dict(),
                "reduction_pct": self.reduction_pct}


def map_error_m(world: World, landmarks: LandmarkMap, gauge: tuple[str, ...]) -> float:
    """Mean distance of the map's surveyed reflector centres from where the world has them,
    the gauge reflectors left out (they define the frame): the figure `twin map` prints (with
    ``--refine-map``, of the map the mission ended with: :func:`final_map`)."""
    from twin.tools.refinement import map_error_m as error_against

    return error_against(landmarks, {r.id: r.xy for r in world.reflectors}, set(gauge))


def final_map(mission: MissionResult, start: LandmarkMap) -> LandmarkMap:
    """The map the mission ended with: ``start``, or its refinement (``--refine-map``) on
    ``start``'s reflectors (the learned ones have no surveyed truth to compare with)."""
    if mission.refinement is None:
        return start
    lm = mission.refinement.landmarks
    rows = [lm.index(n) for n in start.ids]
    return type(start)(start.ids, lm.xy_m[rows], lm.diameter_m[rows])


def reduction_pct(initial: MapStats, optimized: MapStats) -> float | None:
    if initial.mean_error_m and optimized.mean_error_m is not None:
        return 100.0 * (1.0 - optimized.mean_error_m / initial.mean_error_m)
    return None


def run_compare(world: World, seed: int, survey_sigma_m: float | None, out: Path,
                run_map: MapRunner, log: Callable[[str], None] = lambda _: None
                ) -> CompareResult:
    """The experiment for one seed: map from the survey of ``seed``, both missions, summary."""
    from twin.mission.maps import landmark_maps, survey_map
    from twin.tools.mapfile import write_map
    from twin.tools.scanfile import write_json_atomic

    mres = survey_map(world, seed, survey_sigma_m)
    write_map(out / "map.yaml", mres, {r.id: r.diameter_m for r in world.reflectors})
    maps = landmark_maps(world, mres)
    missions = {}
    for name in MAPS:
        log(f"mission with the {name} map")
        missions[name] = run_map(name, maps[name], out / name, mres)
    s0, s1 = (MapStats.of(missions[n], map_error_m(world, final_map(missions[n], maps[n]),
                                                   mres.gauge)) for n in MAPS)
    res = CompareResult(world.name, seed,
                        world.survey.sigma_m if survey_sigma_m is None else survey_sigma_m,
                        s0, s1, reduction_pct(s0, s1), missions)
    write_json_atomic(out / "summary.json", res.summary())
    return res
