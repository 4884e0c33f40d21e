"""The station policy (arrival contract), pure: estimate, target, limits -> print / re-approach
/ skip with reason. Includes the case the old mission got wrong: a station whose settled
estimate was still off the tolerance was printed without any limit or report."""

from __future__ import annotations

import math

import numpy as np
import pytest

from twin.core.geometry import transform_points
from twin.core.integrity import IntegrityConfig
from twin.core.localizer import PoseEstimate
from twin.robot.policy import ArrivalConfig, ArrivalLimits, StationPolicy, arrival_limits

TARGET = (3.0, 4.0, math.pi / 2)
LIMITS = ArrivalLimits(pos_tol_m=0.01, yaw_tol_rad=0.005, max_reapproaches=2,
                       max_offset_m=0.05, max_yaw_rad=0.02)
COV_OK = np.diag([0.002**2, 0.002**2, 0.001**2])


def est(dx: float = 0.0, dyaw: float = 0.0, status: str = "ok",
        cov: np.ndarray = COV_OK, reasons: tuple[str, ...] = ()) -> PoseEstimate:
    return PoseEstimate(TARGET[0] + dx, TARGET[1], TARGET[2] + dyaw, cov, status,  # type: ignore[arg-type]
                        ("a", "b", "c"), 0.002, 6, reasons=reasons)


POLICY = StationPolicy(LIMITS, IntegrityConfig())


@pytest.mark.parametrize("n", [1, 2, 3])
def test_on_target_prints_at_any_approach(n: int) -> None:
    d = POLICY.decide(est(0.004, 0.001), TARGET, n)
    assert (d.action, d.reason) == ("print", "")
    np.testing.assert_allclose(d.offset_m, 0.004, atol=1e-12)
    np.testing.assert_allclose(d.yaw_offset_rad, 0.001, atol=1e-12)


@pytest.mark.parametrize(("dx", "dyaw"), [(0.0134, 0.0), (0.0, 0.006), (0.03, -0.01)])
def test_off_target_reapproaches_while_it_may(dx: float, dyaw: float) -> None:
    for n in (1, 2):  # max_reapproaches = 2: after the 1st and the 2nd drive
        assert POLICY.decide(est(dx, dyaw), TARGET, n).action == "reapproach"


def test_the_case_that_failed_prints_with_the_offset_reported() -> None:
    """13.4 mm off after both re-approaches (mujoco 4.1.0, issue 10): within the reach-derived
    limit the wall still lands where the estimate says, so it prints, the offset reported."""
    d = POLICY.decide(est(0.0134), TARGET, 3)
    assert d.action == "print"
    np.testing.assert_allclose(d.offset_m, 0.0134, atol=1e-12)


@pytest.mark.parametrize(("dx", "dyaw"), [(0.06, 0.0), (0.0, 0.03), (0.0, -0.03)])
def test_beyond_the_reach_limit_skips_after_the_reapproaches(dx: float, dyaw: float) -> None:
    d = POLICY.decide(est(dx, dyaw), TARGET, 3)
    assert d.action == "skip"
    assert d.reason.startswith("arrival offset") and "after 2 re-approaches" in d.reason


def test_skips_before_any_reapproach() -> None:
    assert POLICY.decide(est(), TARGET, 1, "drive timeout").reason == "drive timeout"
    d = POLICY.decide(est(0.03, status="degraded", reasons=("only 2 reflectors",)), TARGET, 1)
    assert (d.action, d.reason) == ("skip", "estimate degraded: only 2 reflectors")
    lost = PoseEstimate(math.nan, math.nan, math.nan, np.full((3, 3), math.nan), "lost", (),
                        math.nan, 0)
    d = POLICY.decide(lost, TARGET, 1)
    assert d.action == "skip" and d.reason == "estimate lost: lost" and math.isnan(d.offset_m)
    big = np.diag([0.04**2, 0.001**2, 0.001**2])  # above the integrity limit (30 mm)
    d = POLICY.decide(est(cov=big), TARGET, 1)
    assert d.action == "skip" and d.reason.startswith("position sigma 40.0 mm above 30.0")
    yaw = np.diag([0.001**2, 0.001**2, np.deg2rad(1.0) ** 2])
    assert POLICY.decide(est(cov=yaw), TARGET, 1).reason.startswith("heading sigma 1.00 deg")


def test_yaw_offset_is_wrapped() -> None:
    d = POLICY.decide(est(0.0, 2 * math.pi + 0.001), TARGET, 1)
    assert d.action == "print"
    np.testing.assert_allclose(d.yaw_offset_rad, 0.001, atol=1e-9)


@pytest.mark.parametrize("sid", ["S1", "S8", "S14"])
def test_default_limits_split_the_reach_margin(paper_world, sid: str) -> None:
    """None limits: half the reach margin for the position, half for the heading at the unit's
    farthest point; an offset inside both keeps every unit point inside the reach ring."""
    st = paper_world.station(sid)
    lim = arrival_limits(ArrivalConfig(), paper_world, st)
    # the margin from the raw geometry (not from twin.world.reach, whose numbers the policy
    # reads): the unit's centreline points against the reach ring around A1 at the target
    lo, hi = paper_world.robot.reach_m
    pts = paper_world.unit(st.unit).geometry.points(0.05)
    T = (st.xy[0], st.xy[1], st.yaw_rad)
    r0 = np.linalg.norm(pts - transform_points(T, [paper_world.robot.arm_base_xy_m])[0], axis=1)
    margin = float(min(r0.min() - lo, hi - r0.max()))
    rho_max = float(np.linalg.norm(pts - np.asarray(st.xy), axis=1).max())
    assert margin > 0.05  # these stations have centimetres to spare (else the test says little)
    # same points, same sums: equal to rounding (1e-9 m)
    np.testing.assert_allclose(lim.max_offset_m, 0.5 * margin, rtol=0, atol=1e-9)
    np.testing.assert_allclose(lim.max_yaw_rad * rho_max, 0.5 * margin, rtol=0, atol=1e-9)
    # the two budgets spend the whole margin: shifted by twice the offset limit straight away
    # from the binding side (toward the ring's edge nearest the unit), a point leaves the ring
    r_lo_side = r0.min() - lo < hi - r0.max()
    nearest = pts[np.argmin(r0)] if r_lo_side else pts[np.argmax(r0)]
    a1 = transform_points(T, [paper_world.robot.arm_base_xy_m])[0]
    away = (nearest - a1) / np.linalg.norm(nearest - a1) * (1.0 if r_lo_side else -1.0)
    a1_far = a1 + 2.2 * lim.max_offset_m * away
    r_far = np.linalg.norm(pts - a1_far, axis=1)
    assert r_far.min() < lo or r_far.max() > hi
    # worst case: the base shifted by the limit and turned by the limit, every point reached
    for sx, sy, sgn in [(1, 0, 1), (0, 1, -1), (-0.7071, 0.7071, 1), (0, -1, -1)]:
        yaw = st.yaw_rad + sgn * lim.max_yaw_rad
        xy = np.array(st.xy) + lim.max_offset_m * np.array([sx, sy])
        a1 = transform_points((xy[0], xy[1], yaw), [paper_world.robot.arm_base_xy_m])[0]
        r = np.linalg.norm(pts - a1, axis=1)
        assert lo - 1e-9 <= r.min() and r.max() <= hi + 1e-9
    fixed = arrival_limits(ArrivalConfig(max_arrival_offset_m=0.02, max_arrival_yaw_rad=0.01),
                           paper_world, st)
    assert (fixed.max_offset_m, fixed.max_yaw_rad) == (0.02, 0.01)


def test_arrival_config_checks() -> None:
    with pytest.raises(ValueError, match="max_reapproaches"):
        ArrivalConfig(max_reapproaches=-1)
    with pytest.raises(ValueError, match="pos_tol_m"):
        ArrivalConfig(pos_tol_m=0.0)
    with pytest.raises(ValueError, match="max_arrival_offset_m"):
        ArrivalConfig(max_arrival_offset_m=-0.1)
