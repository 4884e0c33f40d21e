"""Static evaluation on the paper world: no walls -> every station ok; walls only take away."""

from __future__ import annotations

import numpy as np
import pytest

from twin.core.landmarks import LandmarkMap
from twin.mission.results import StationResult
from twin.sweep.runner import mission_rows, seed_sequence
from twin.sweep.static import evaluate_static, phase_plan


@pytest.fixture(scope="module")
def rows(paper_world):
    from twin.sim.simulation import Simulation

    w = paper_world
    lm = LandmarkMap(tuple(r.id for r in w.reflectors), np.array([r.xy for r in w.reflectors]),
                     np.array([r.diameter_m for r in w.reflectors]))
    with Simulation(w, threads=False) as sim:
        return evaluate_static(sim, w, lm, seed_sequence("0123456789abcdef"), phases="all")


def test_phase_plan() -> None:
    assert phase_plan(3, "arrival") == [(0, [0]), (1, [1]), (2, [2])]
    assert phase_plan(2, "all") == [(0, [0, 1]), (1, [0, 1])]


def test_phase0_all_ok_and_small_errors(rows, paper_world) -> None:
    p0 = [r for r in rows if r.phase == 0]
    assert len(p0) == len(paper_world.stations)
    assert all(r.status == "ok" for r in p0)
    assert max(r.pos_error_m for r in p0) < 0.01
    assert max(r.heading_error_rad for r in p0) < np.deg2rad(0.2)
    assert all(r.n_wrong == 0 and r.n_matched >= 3 for r in p0)
    assert all(r.crlb_pos_sigma_m is not None and r.crlb_pos_sigma_m < 0.01 for r in p0)


def test_walls_only_take_reflectors_away(rows, paper_world) -> None:
    n = len(paper_world.stations)
    vis = np.zeros((n, n))
    for r in rows:
        vis[r.station_index, r.phase] = r.n_visible
    mean = vis.mean(axis=0)
    assert np.all(np.diff(mean) <= 0.15), mean  # on average never more as walls grow
    assert mean[-1] < mean[0] - 2
    # per station, a later phase almost never sees more (flag noise may add one)
    assert np.all(np.diff(vis, axis=1) <= 1)


def _station(sid: str, err: float, printed: bool) -> StationResult:
    return StationResult(
        id=sid, unit="U1", target=(1.0, 2.0, 0.0), est=(1.0, 2.0, 0.0), truth=(1.0, 2.0, 0.0),
        pos_error_m=err, yaw_error_rad=-0.001, n_matched=4, used=("l1", "l2", "l3", "l4"),
        status="ok" if printed else "degraded", printed=printed,
        skip_reason="" if printed else "estimate degraded: only 2 reflectors",
        placement_error_m=0.001 if printed else float("nan"), n_visible=5, n_detections=6,
        drive_s=10.0, print_s=5.0, pos_sigma_m=0.002, gdop=1.7 if printed else float("inf"),
        residual_m=0.004)


def test_mission_rows_adapter(paper_world) -> None:
    class Res:  # the only attribute mission_rows reads
        stations = (_station("S1", 0.002, True), _station("S2", float("nan"), False))

    rows = mission_rows(Res(), paper_world)  # type: ignore[arg-type]
    assert [r["station"] for r in rows] == ["S1", "S2"] and [r["phase"] for r in rows] == [0, 1]
    assert rows[0]["pos_error_m"] == 0.002 and rows[0]["heading_error_rad"] == 0.001
    assert rows[1]["pos_error_m"] is None and rows[1]["printed"] is False
    assert rows[0]["matched_ids"] == "l1,l2,l3,l4" and rows[0]["skip_reason"] is None
    assert rows[0]["gdop_used"] == 1.7 and rows[0]["residual_m"] == 0.004
    assert rows[1]["gdop_used"] is None and rows[1]["skip_reason"].startswith("estimate")
