"""Reflector SLAM back end (issue 28, item 2): core only, synthetic data, seeded.

The site is the paper's (9 reflectors of worlds/paper_workshop.yaml, gauge l1/l2), surveyed
with 1 cm sigma; the robot visits six stations inside the plan (30 scan instants at each, 10
while driving between; 15 and 6 for the 24-seed statistics), two scanners, 5 mm range noise,
1 mrad bearing noise (SensorNoise)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
import yaml
from conftest import PAPER_WORLD
from numpy.typing import NDArray
from scipy.stats import chi2

from twin.core.mapping import build_map
from twin.core.slam import SlamBackend, SlamConfig, SlamStep
from twin.core.slam.factors import between_error, between_jacobians, observation_jacobians
from twin.core.slam.synthetic import EXTRINSICS, PAPER_STATIONS, simulate_steps, station_path
from twin.core.survey import simulate_survey
from twin.core.trilateration import Observations, jacobians, predict

DOC = yaml.safe_load(PAPER_WORLD.read_text())
IDS = [r["id"] for r in DOC["reflectors"]]
TRUTH = np.array([r["xy"] for r in DOC["reflectors"]], float)
SIDES = {r["id"]: 1 if r["side"] == "left" else -1 for r in DOC["reflectors"]
         if r["side"] != "gauge"}
STATIONS = list(PAPER_STATIONS)
NEW_XY = np.array([8.8, 5.0])  # an unsurveyed reflector right of the plan
COV0 = np.diag([0.01**2, 0.01**2, 0.002**2])  # start pose: 1 cm, 0.1 deg (a localizer fix)
SEEDS = range(24)  # NEES over 24 x 14 = 336 dof: a 30 % overconfidence is 5 sigma off
FloatArray = NDArray[np.float64]


def _run(seed: int, unlabelled=None, config: SlamConfig | None = None,  # type: ignore[no-untyped-def]
         stations=STATIONS, rest: int = 30, drive: int = 10,  # type: ignore[no-untyped-def]
         strip: bool = False):
    rng = np.random.default_rng(seed)
    survey = simulate_survey(IDS, TRUTH, rng, sigma_m=0.01)
    mres = build_map(survey, SIDES)
    path = station_path(stations, rest, drive)
    tags = [f"S{1 + min(k // (rest + drive), len(stations) - 1)}" for k in range(len(path))]
    steps = simulate_steps(path, dict(zip(IDS, TRUTH, strict=True)), rng, unlabelled=unlabelled,
                           tags=tags)
    if strip:  # the same draws without the unlabelled detections
        steps = [_labelled_only(s) for s in steps]
    be = SlamBackend(survey, mres.optimized_xy_m, path[0] + rng.normal(0.0, np.sqrt(np.diag(COV0))),
                     COV0, config)
    poses = np.array([be.update(s)[0] for s in steps])
    return be, mres, poses, path


def _labelled_only(s: SlamStep) -> SlamStep:
    k = np.array([i is not None for i in s.ids], dtype=bool)
    return replace(s, T_base_scanner=s.T_base_scanner[k], z=s.z[k], cov_rb=s.cov_rb[k],
                   ids=tuple(i for i in s.ids if i is not None))


def _errors(be: SlamBackend, mres) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:  # type: ignore[no-untyped-def]
    lm = be.landmark_map({})
    est = np.array([lm.xy_m[lm.ids.index(i)] for i in IDS])
    free = slice(2, None)  # l3..l9 (the gauge is exact in both)
    e_survey = np.hypot(*(mres.optimized_xy_m - TRUTH)[free].T)
    d = (est - TRUTH)[free].ravel()
    rows = [2 * lm.ids.index(i) + c for i in IDS[2:] for c in (0, 1)]
    C = lm.cov_joint[np.ix_(rows, rows)]
    return e_survey, np.hypot(*(est - TRUTH)[free].T), d, C


def test_odometry_jacobians_against_finite_differences() -> None:
    rng = np.random.default_rng(0)
    for _ in range(5):
        Ti, Tj = rng.normal(0, 3, 3), rng.normal(0, 3, 3)
        z = rng.normal(0, 1, 3)
        Ji, Jj = between_jacobians(Ti, Tj)
        h = 1e-6
        for J, which in ((Ji, 0), (Jj, 1)):
            num = np.zeros((3, 3))
            for c in range(3):
                dp = np.zeros(3)
                dp[c] = h
                a = (Ti + dp, Tj) if which == 0 else (Ti, Tj + dp)
                b = (Ti - dp, Tj) if which == 0 else (Ti, Tj - dp)
                num[:, c] = (between_error(*a, z) - between_error(*b, z)) / (2 * h)
            np.testing.assert_allclose(J, num, atol=1e-8)  # central differences: O(h^2)


def test_observation_jacobians_are_the_localizers() -> None:
    rng = np.random.default_rng(1)
    T = np.array([2.0, 3.0, 0.7])
    L = rng.uniform(-8, 8, (6, 2))
    Tbs = EXTRINSICS[rng.integers(0, 2, 6)]
    obs = Observations(Tbs, L, predict(T, Tbs, L) + 0.01, np.broadcast_to(np.eye(2), (6, 2, 2)),
                       np.arange(6), ("",) * 6)
    e, Jp, Jl = observation_jacobians(T, obs)
    Jp_ref, Jl_ref = jacobians(T, Tbs, L)
    np.testing.assert_allclose(Jp, Jp_ref, rtol=0, atol=1e-12)
    np.testing.assert_allclose(Jl, Jl_ref, rtol=0, atol=1e-12)
    h = 1e-6
    for c in range(2):
        dl = np.zeros(2)
        dl[c] = h
        num = (predict(T, Tbs, L + dl) - predict(T, Tbs, L - dl)) / (2 * h)
        np.testing.assert_allclose(Jl[:, :, c], num, atol=1e-7)
    np.testing.assert_allclose(e, predict(T, Tbs, L) - obs.z, atol=1e-12)


def test_smoother_gradient_against_finite_differences() -> None:
    """g = J^T W e of every factor (survey, prior, odometry, observations) is half the
    gradient of the cost: checked by central differences over the whole state."""
    be, _, _, _ = _run(3, stations=STATIONS[:2])
    sm = be.sm
    x = sm.state() + np.random.default_rng(2).normal(0, 1e-3, sm.state().shape)
    sm.set_state(x)
    _, g, _ = sm.normal()
    num = np.zeros_like(x)
    h = 1e-6
    for c in range(x.size):
        d = np.zeros_like(x)
        d[c] = h
        sm.set_state(x + d)
        cp = sm.normal()[2]
        sm.set_state(x - d)
        cm = sm.normal()[2]
        num[c] = (cp - cm) / (4 * h)
    sm.set_state(x)
    scale = np.max(np.abs(g))
    np.testing.assert_allclose(g, num, atol=1e-5 * scale)


@pytest.fixture(scope="module")
def site_runs() -> list[tuple[FloatArray, FloatArray, FloatArray, FloatArray]]:
    return [_errors(*_run(s, rest=15, drive=6)[:2]) for s in SEEDS]


def test_refined_map_beats_the_survey(site_runs) -> None:  # type: ignore[no-untyped-def]
    """Issue 28's bar: mean reflector error at most a quarter of the survey's and at most
    5 mm (a map error that leaves most of DIN 18202's 16-20 mm to the pose), over 24 seeds.
    Reason it holds: each reflector is ranged ~500 times from 6 places at 5 mm, which pins
    it to about 1-2 mm relative to l1/l2 (seen as often), against 5-40 mm from the tape."""
    survey = np.array([r[0].mean() for r in site_runs])
    refined = np.array([r[1].mean() for r in site_runs])
    assert refined.mean() <= 0.25 * survey.mean(), (refined, survey)
    assert refined.mean() <= 0.005, refined


def test_map_nees_is_consistent(site_runs) -> None:  # type: ignore[no-untyped-def]
    """Sum over seeds of e^T C^-1 e (14 coordinates each) in chi2's two-sided 99 % interval."""
    nees = np.array([d @ np.linalg.solve(C, d) for _, _, d, C in site_runs])
    dof = 14 * len(nees)
    lo, hi = chi2.ppf([0.005, 0.995], dof)
    assert lo <= nees.sum() <= hi, (nees, lo, hi)


def test_gauge_stays_the_map_frame() -> None:
    be, mres, _, _ = _run(4, stations=STATIONS[:3])
    lm = be.landmark_map({})
    assert lm.ids[:2] == ("l1", "l2")
    np.testing.assert_array_equal(lm.xy_m[:2], TRUTH[:2])  # bit for bit: not in the state
    np.testing.assert_array_equal(lm.cov_joint[:4], 0.0)
    assert "l1" not in be.ids and "l2" not in be.ids


def _new_reflector(k: int, T: FloatArray) -> FloatArray:
    return NEW_XY[None]


def test_unsurveyed_reflector_learned_and_promoted_after_enough_views() -> None:
    cfg = SlamConfig()
    be, _, _, path = _run(5, unlabelled=_new_reflector, config=cfg)
    assert list(be.learned) == ["new1"]
    lr = be.learned["new1"]
    p = cfg.promotion
    assert lr.views >= p.min_views and lr.viewpoints >= p.min_viewpoints
    assert lr.first_seen == "S1"
    # three viewpoints 1 m apart: not before the robot has driven 2 m from S1
    assert math.dist(path[lr.promoted_at][:2], STATIONS[0][:2]) >= 2 * p.viewpoint_spacing_m
    lm = be.landmark_map({})
    xy = lm.xy_m[lm.ids.index("new1")]
    assert math.dist(xy, NEW_XY) <= 0.010  # the 10 mm for a learned reflector
    strict = replace(cfg, promotion=replace(p, min_viewpoints=99))
    assert _run(5, unlabelled=_new_reflector, config=strict)[0].learned == {}


def _learning(until_promoted: bool):  # type: ignore[no-untyped-def]
    """The site's stations driven with the unsurveyed reflector (seed 5), up to the update
    that promotes it or to the end: the back end, the true path and the generator."""
    rng = np.random.default_rng(5)
    survey = simulate_survey(IDS, TRUTH, rng, sigma_m=0.01)
    mres = build_map(survey, SIDES)
    path = station_path(STATIONS, 30, 10)
    steps = simulate_steps(path, dict(zip(IDS, TRUTH, strict=True)), rng,
                           unlabelled=_new_reflector)
    be = SlamBackend(survey, mres.optimized_xy_m, path[0], COV0)
    for s in steps:
        be.update(s)
        if until_promoted and be.learned:
            break
    return be, path, rng


def test_pose_and_map_right_after_a_promotion() -> None:
    """The update that promotes a reflector adds a map row after its solve: the pose, the next
    gate and the map read a covariance of the new size at once (it raised IndexError)."""
    be, _, _ = _learning(until_promoted=True)
    assert be.learned, "never promoted"
    T, P = be.pose()
    H, _, _ = be.sm.normal()  # the information of the current layout, at the current state
    c = be.sm.layout.pose_cols(len(be.sm.poses) - 1)
    np.testing.assert_allclose(P, np.linalg.inv(H)[np.ix_(c, c)], rtol=1e-9)  # rounding only
    lm = be.landmark_map({})
    assert "new1" in lm.ids and lm.cov_joint is not None
    assert lm.cov_joint.shape == (2 * len(lm.ids), 2 * len(lm.ids))


def test_one_station_never_promotes() -> None:
    be, _, _, _ = _run(6, unlabelled=_new_reflector, stations=STATIONS[:1])
    assert be.learned == {} and be.candidates[0].views == 2 * 29  # both scanners, every scan


def _decoy_and_echoes(seed: int):  # type: ignore[no-untyped-def]
    rng = np.random.default_rng(100 + seed)
    column, rho = np.array([8.5, 11.0]), 0.5  # foil-wrapped column: the glint faces the robot

    def points(k: int, T: FloatArray) -> FloatArray:
        u = (T[:2] - column) / np.linalg.norm(T[:2] - column)
        out = [column + rho * u]
        if rng.random() < 0.3:  # a spurious echo somewhere on site
            out.append(rng.uniform([-3.0, -2.0], [10.0, 16.0]))
        return np.array(out)
    return points


def test_candidates_are_told_apart_by_identity() -> None:
    """Two candidates seen alike (same station, one viewpoint at the same place): promoting the
    second removes it, not the first (value equality compared their arrays and raised
    ValueError: the integrity campaign's ideal-s11-spurious mission)."""
    from twin.core.slam.candidates import Candidate

    a, b = Candidate("S1"), Candidate("S1")
    for c in (a, b):
        c.add(np.zeros(2), np.array([5.0, 5.0]), np.eye(2) * 1e-4, np.eye(2) * 1e-4, 1.0)
    cands = [a, b]
    cands.remove(b)
    assert cands == [a] and cands[0] is a


@pytest.mark.parametrize("offset_m", [0.03, 0.2, 0.45])
def test_nothing_learned_beside_a_mapped_reflector(offset_m: float) -> None:
    """A steady target ``offset_m`` beside l5, seen from every station as a new reflector
    would be (a decoy pole, or l5 itself through a bias the association rejected): within the
    decoy radius of a mapped reflector it is never learned (it would be one reflector twice);
    the same target 1.5 m away is (the control: the promotion itself works here)."""
    l5 = TRUTH[IDS.index("l5")]

    def beside(k: int, T: FloatArray) -> FloatArray:
        return (l5 + np.array([0.0, -offset_m]))[None]

    assert _run(5, unlabelled=beside)[0].learned == {}
    far = _run(5, unlabelled=lambda k, T: (l5 + np.array([0.0, -1.5]))[None])[0]
    assert list(far.learned) == ["new1"]


def test_decoys_and_spurious_echoes_not_promoted_and_do_not_steer() -> None:
    be, _, poses, _ = _run(7, unlabelled=_decoy_and_echoes(7))
    assert be.learned == {}
    assert len(be.candidates) > 1
    _, _, clean, _ = _run(7, unlabelled=_decoy_and_echoes(7), strip=True)
    np.testing.assert_array_equal(poses, clean)  # same bits: candidates never enter the state


def test_no_twin_beside_a_learned_reflector() -> None:
    """Once a reflector is learned, a target 2 cm beside it (the same reflector seen through a
    pose error, outside the learned one's tight gate, or a decoy) is never learned as a second
    reflector: the paper_installed mission of survey seed 9 learned n2 twice, 6 mm apart, and
    the next fix there saw one detection inside two gates (no finite protection level)."""
    def twin(k: int, T: FloatArray) -> FloatArray:
        pts = [NEW_XY]
        if k >= 80:  # from the third station on: by then new1 is learned
            pts.append(NEW_XY + np.array([0.0, 0.02]))
        return np.array(pts)

    be = _run(5, unlabelled=twin)[0]
    assert list(be.learned) == ["new1"], be.learned
    assert be.learned["new1"].promoted_at < 80  # the case is the one described


def test_a_relocalization_jump_does_not_associate_by_guess() -> None:
    """After a relocalization the odometry is unknown (1 m, 1 rad): a detection of a reflector
    not yet learned, 1.7 m from a learned one (and farther from any surveyed one), is inside
    that one's gate at the vague prediction.
    Taken as its observation it dragged pose and map (the FZK-Haus mission, 12 reflectors set
    up at S1: a learned reflector 176 mm in one update, the pose 0.85 m off); a prediction
    vaguer than targets are apart associates nothing unlabelled."""
    be, path, rng = _learning(until_promoted=False)
    assert list(be.learned) == ["new1"]
    before = be.sm.map_xy.copy()
    T_true = path[-1] + np.array([0.6, -0.4, 0.0])  # the robot moved while tracking was lost
    other = NEW_XY + np.array([1.7, 0.0])  # a reflector set up later, not learned yet
    jump = simulate_steps(np.array([path[-1], T_true]), dict(zip(IDS, TRUTH, strict=True)),
                          rng, unlabelled=lambda k, T: other[None])[0]
    labels = tuple(None if i is None else i for i in jump.ids)
    assert labels.count(None) == 2  # the other reflector, by both scanners
    # the odometry as the refiner gives it after a jump: the relocalized pose, 1 m / 1 rad
    rel = jump.odometry + np.array([0.02, -0.02, 0.01])  # a relocalization a few cm off
    be.update(replace(jump, odometry=rel, odometry_cov=np.eye(3)))
    moved = np.hypot(*(be.sm.map_xy - before).T)
    assert moved.max() <= 0.003, moved  # the map holds: 3 mm, a few of its sigmas
    assert math.dist(be.pose()[0][:2], T_true[:2]) <= 0.01  # the surveyed ones fix the pose


def test_a_viewpoints_repeated_views_count_once() -> None:
    """A candidate seen 30 times from each of 3-5 places, each place's views sharing one
    measurement error (the same beams on the same post) and one pose error: its fused
    covariance covers the fused error (mean NEES of 2 dof over 400 draws within its 99.9 %
    chi2 band). Averaging a place's measurement part down by its view count (white noise)
    claimed a covariance 8-17x too small: mean NEES 25.6."""
    from twin.core.slam.candidates import Candidate

    rng = np.random.default_rng(11)
    truth = np.array([5.0, 5.0])
    meas = np.diag([0.006**2, 0.003**2])  # one view: 6 mm along the ray, 3 mm across
    pose = np.diag([0.001**2, 0.001**2])
    nees = []
    for _ in range(400):
        c = Candidate("S1")
        for k in range(int(rng.integers(3, 6))):
            place = np.array([1.5 * k, 0.0])
            shared = rng.multivariate_normal(np.zeros(2), meas + pose)
            for _ in range(30):
                c.add(place, truth + shared, meas, pose, 1.0)
        xy, cov = c.estimate()
        e = xy - truth
        nees.append(float(e @ np.linalg.solve(cov, e)))
    lo, hi = chi2.ppf([0.0005, 0.9995], 2 * len(nees)) / len(nees)
    assert lo <= np.mean(nees) <= hi, np.mean(nees)
