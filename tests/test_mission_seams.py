"""The mission's seams: determinism from the seed, observers, the injectable stepper and
clock, the plant's hooks, and one full-fidelity printed layer (real arm, short unit)."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import mujoco
import numpy as np
import pytest
from conftest import print_anyway

from twin.core.landmarks import LandmarkMap
from twin.mission import MissionConfig, MissionResult
from twin.mission.loop import run_mission
from twin.mission.maps import landmark_maps, survey_map
from twin.robot.observer import MissionObserver
from twin.world import World, load_world

ROOT = Path(__file__).resolve().parents[1]
SEED = 1
SHORT = print_anyway(MissionConfig(fast_print=True, station_order=("S1", "S2")))


@pytest.fixture(scope="module")
def world() -> World:
    w = load_world(ROOT / "worlds" / "paper_workshop.yaml")
    return dataclasses.replace(w, scanner=dataclasses.replace(w.scanner, samples=720,
                                                              rate_hz=10))


@pytest.fixture(scope="module")
def optimized(world: World) -> LandmarkMap:
    return landmark_maps(world, survey_map(world, SEED))["optimized"]


class Log(MissionObserver):
    def __init__(self) -> None:
        self.calls: list[tuple[str, float]] = []
        self.events: list[tuple[str, str, str]] = []
        self.n_odometry = self.n_truth = self.n_scans = self.n_estimates = self.n_ticks = 0
        self.stations: list[tuple[str, str]] = []  # (start | end, station)
        self.n_changes = 0

    def on_mission_start(self, t_s, landmarks, extrinsics) -> None:  # type: ignore[no-untyped-def]
        self.calls.append(("start", t_s))
        assert len(landmarks) > 3 and len(extrinsics) == 2

    def on_tick(self, t_s) -> None:  # type: ignore[no-untyped-def]
        self.n_ticks += 1
        self.calls.append(("tick", t_s))

    def on_station_start(self, t_s, station) -> None:  # type: ignore[no-untyped-def]
        self.stations.append(("start", station))
        self.calls.append(("station start", t_s))

    def on_station_end(self, t_s, station) -> None:  # type: ignore[no-untyped-def]
        self.stations.append(("end", station))
        self.calls.append(("station end", t_s))

    def on_model_change(self, change) -> None:  # type: ignore[no-untyped-def]
        assert callable(change)
        self.n_changes += 1

    def on_odometry(self, t_s, v_xy_base_m_s, wz_rad_s, dt_s) -> None:  # type: ignore[no-untyped-def]
        self.n_odometry += 1
        self.calls.append(("odometry", t_s))

    def on_truth(self, t_s, pose_world) -> None:  # type: ignore[no-untyped-def]
        self.n_truth += 1
        assert pose_world.shape == (3,)

    def on_scans(self, t_s, scans) -> None:  # type: ignore[no-untyped-def]
        self.n_scans += 1
        self.calls.append(("scans", t_s))

    def on_estimate(self, t_s, pose_map, cov, status) -> None:  # type: ignore[no-untyped-def]
        self.n_estimates += 1
        self.calls.append(("estimate", t_s))
        assert pose_map.shape == (3,) and cov.shape == (3, 3)

    def on_event(self, t_s, station, kind, detail) -> None:  # type: ignore[no-untyped-def]
        self.events.append((station, kind, detail))
        self.calls.append(("event", t_s))

    def on_mission_end(self, t_s) -> None:  # type: ignore[no-untyped-def]
        self.calls.append(("finish", t_s))


def _reports(r: MissionResult) -> list[tuple]:
    """The station reports (no wall-clock field in them), NaN made comparable."""
    return [tuple("nan" if isinstance(v, float) and math.isnan(v) else v
                  for v in dataclasses.astuple(s)) for s in r.stations]


@pytest.fixture(scope="module")
def observed(world: World, optimized: LandmarkMap) -> tuple[MissionResult, Log, list[int]]:
    log, steps = Log(), []

    def stepper(m: mujoco.MjModel, d: mujoco.MjData, nstep: int) -> None:
        steps.append(nstep)
        mujoco.mj_step(m, d, nstep=nstep)

    ticks = iter(range(10**9))
    r = run_mission(world, optimized, SHORT, SEED, progress=False, observers=[log],
                    stepper=stepper, clock=lambda: float(next(ticks)))
    return r, log, steps


@pytest.mark.numeric
def test_one_seed_gives_identical_station_reports(world: World, optimized: LandmarkMap,
                                                  observed) -> None:
    again = run_mission(world, optimized, SHORT, SEED, progress=False)
    first = observed[0]
    assert _reports(again) == _reports(first)  # exactly, not approximately
    np.testing.assert_array_equal(again.traj_est, first.traj_est)
    np.testing.assert_array_equal(again.traj_truth, first.traj_truth)
    other = run_mission(world, optimized, dataclasses.replace(SHORT, station_order=("S1",)),
                        SEED + 1, progress=False)
    assert other.stations[0].est != first.stations[0].est  # the seed matters


@pytest.mark.numeric
def test_observers_hear_the_run_in_time_order(observed) -> None:
    r, log, steps = observed
    assert log.calls[0][0] == "start" and log.calls[-1][0] == "finish"
    t = [c[1] for c in log.calls]
    assert all(b >= a for a, b in zip(t, t[1:], strict=False))
    assert log.n_odometry == log.n_truth == r.n_control_ticks  # every tick, measured odometry
    assert log.n_ticks == r.n_control_ticks  # the lifecycle tick (faults, video frames)
    # each station heard as start then end, in the mission's order
    assert log.stations == [(e, s) for s in SHORT.station_order for e in ("start", "end")]
    # a printed station lowers and raises the legs (two model changes) and grows its wall
    n_printed = sum(s.printed for s in r.stations)
    assert log.n_changes >= 3 * n_printed
    assert log.n_scans == r.n_scans
    # one estimate per fused scan set plus one per filter reset (after the initial fix, before
    # every re-approach and print); a measurement the filter is not reset to is no estimate
    n_resets = 1 + sum(s.n_approaches - 1 + int(s.printed) for s in r.stations)
    assert log.n_estimates == r.n_scans + n_resets
    # which station prints and after how many approaches is an outcome of the chaotic closed
    # loop (it changes with the host's float kernels): asserted as properties. Each station,
    # in the mission's order, is heard as "arrived" and then exactly one terminal event, the
    # one its report gives.
    terminal = {"printed", "skipped", "print failed"}
    kinds = [(s, k) for s, k, _ in log.events if k != "reset"]
    assert kinds == [e for st in r.stations for e in ((st.id, "arrived"), (st.id, st.print_status))]
    assert [st.id for st in r.stations] == list(SHORT.station_order)
    assert all(st.print_status in terminal for st in r.stations)
    resets = [(s, d.split()[0]) for s, k, d in log.events if k == "reset"]
    assert len(resets) == n_resets and resets[0] == ("", "global")
    assert all(how == "prior" for _, how in resets[1:])


def test_injected_stepper_and_clock(observed) -> None:
    r, _, steps = observed
    assert len(steps) == r.n_control_ticks and sum(steps) == r.n_physics_steps
    # the fake clock advances by 1 per reading: two readings around each step and each cast
    assert r.physics_wall_s == pytest.approx(r.n_control_ticks)
    assert r.scan_wall_s == pytest.approx(r.n_scans)


def test_full_fidelity_printed_layer(world: World, optimized: LandmarkMap) -> None:
    """One layer of the shortest printable unit (U15, 0.9 m) with the real arm: IK joint
    trajectory at the print speed, the wall revealed as the nozzle passes.

    Nozzle RMS bound: the 10 mm arrival tolerance (``arrival.pos_tol_m``): tracking must never
    misplace the wall more than localization may (measured 1.4 mm).
    """
    cfg = print_anyway(MissionConfig(station_order=("S15",), start_at_home=False, layers=1))
    r = run_mission(world, optimized, cfg, SEED, progress=False)
    st = r.stations[0]
    assert st.printed, st.skip_reason
    assert 0.0 < st.nozzle_rms_m < cfg.arrival.pos_tol_m
    # the wall lands where the estimate says: misplacement of the size of the pose error,
    # lever arm at most the reach (2.7 m)
    assert st.placement_error_m <= st.pos_error_m + 2.7 * abs(st.yaw_error_rad) + 1e-6
    assert st.print_s > 0.9 / cfg.print_speed_m_s  # at most the print speed along the path
    assert math.isfinite(st.gdop) and st.residual_m < 0.05
