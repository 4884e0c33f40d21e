"""Error budget: the ideal preset gives today's station errors; each source alone moves the
station estimates as its geometry predicts; the CLI writes the contract's files."""

from __future__ import annotations

import csv
import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from twin.budget.evaluate import station_errors
from twin.cli.main import main
from twin.core.bias import bias_jacobian
from twin.core.geometry import rot2, wrap_angle
from twin.world.imperfections import Imperfections, ScannerTerms

DATA = Path(__file__).resolve().parent / "data"
ROOT = Path(__file__).resolve().parents[1]
BOTH = ("scanner_front_left", "scanner_rear_right")


def quiet(world):
    """Range noise 0.1 mm, no echo noise: station shifts are geometry, not noise (at 5 mm the
    per-station noise, ~2 mm, would hide a 1 mm check)."""
    sc = world.scanner
    return replace(world, scanner=replace(sc, range_sigma_m=1e-4, intensity=replace(
        sc.intensity, noise_rel=0.0)))


def with_terms(world, **terms):
    t = ScannerTerms(**terms)
    return replace(quiet(world),
                   imperfections=Imperfections(scanners=tuple((n, t) for n in BOTH)))


@pytest.fixture(scope="module")
def today(paper_world):
    return station_errors(paper_world, seed=1)


@pytest.fixture(scope="module")
def ideal(paper_world):
    return station_errors(quiet(paper_world), seed=1)


@pytest.mark.numeric
def test_ideal_reproduces_todays_station_errors(today) -> None:
    """Golden static errors (scripts/golden_ideal.py; seed 1, optimized map): first recorded
    with the code before imperfections (commit b215c3e), regenerated once, deliberately, for
    the R2000 wire format (whole millimetres, integer amplitudes).

    Not bit for bit: the solve goes through numpy's SIMD kernels and LAPACK, which differ per
    CPU in the last bits (~1e-16 relative, 1e-15 m on 10 m coordinates, a few times that after
    the Gauss-Newton iterations; two hosts gave 3.6e-16 m apart). 1 nm is far above that and
    far below what a change of the computation gives (a detection or an observation gated
    differently moves a station by micrometres or more)."""
    ideal = today
    ref = json.loads((DATA / "ideal_static_errors_seed1.json").read_text())
    assert ideal.station == tuple(ref)
    got = ideal.pos_error_m
    for k, sid in enumerate(ideal.station):
        if ref[sid] is None:
            assert not ideal.estimated[k]
        else:
            assert ideal.estimated[k]
            np.testing.assert_allclose(got[k], ref[sid], rtol=0, atol=1e-9, err_msg=sid)


@pytest.fixture(scope="module")
def marginal_map(paper_world):
    """The optimized map without its joint covariance: the fix weights each reflector's own
    block only (the weighting before issue 27). The mount physics is what is tested; with the
    joint weighting (the default) every reflector's weight depends on the pose through the
    map's correlations and the same detections move the fix by up to 1.2 mm more, which the
    0.5 mm bound (re-weighting under the block weights) is not about."""
    from twin.budget.evaluate import maps_for

    return replace(maps_for(paper_world, 1)["optimized"], cov_joint=None)


@pytest.fixture(scope="module")
def ideal_marginal(paper_world, marginal_map):
    return station_errors(quiet(paper_world), seed=1, landmarks=marginal_map)


@pytest.mark.parametrize("d", [(0.02, 0.0), (0.0, -0.03), (0.015, 0.015)])
def test_mount_offset_moves_every_station_by_it(paper_world, ideal_marginal, marginal_map,
                                                d) -> None:
    """Both scanners truly stand at nominal + d: the localizer puts the base at truth + R d."""
    ideal = ideal_marginal
    e = station_errors(with_terms(paper_world, mount_error=(*d, 0.0)), seed=1,
                       landmarks=marginal_map)
    ok = e.estimated & ideal.estimated
    assert ok.sum() >= 12
    miss = [float(np.linalg.norm(e.est[k, :2] - ideal.est[k, :2]
                                 - rot2(ideal.truth[k, 2]) @ np.asarray(d)))
            for k in np.flatnonzero(ok)]
    # 0.5 mm: re-weighting of the same detections (the shift is 15-30 mm); one station may
    # see a reflector past a wall edge differently from the moved scanner (S13: 8 mm)
    assert sorted(miss)[-2] < 5e-4, miss


def _bias_cases():
    # sizes inside the localizer's outlier gate (NIS 13.8 at 5 mm noise): larger biases make
    # it drop the biased observations, which the linear model does not describe
    return [("range_offset_m", 0.01, (BOTH[0],)), ("range_offset_m", -0.008, (BOTH[1],)),
            ("mount_yaw", math.radians(0.1), BOTH), ("mount_yaw", math.radians(-0.05), BOTH[:1])]


@pytest.mark.parametrize("kind, value, scanners", _bias_cases())
def test_bias_moves_stations_as_the_linear_model_predicts(paper_world, kind, value,
                                                          scanners) -> None:
    """A range offset or a mount yaw error moves each observation by G b (G from
    twin.core.bias, the consider covariance's Jacobian); the pose moves as the solve of the
    ideal observations moved by G b. Both runs use the
    same scans as station_errors (its seed stream and walls, phase = station index). A mount
    yaw turns every bearing by it (0.1 deg: 17 mm at 10 m); the base turns the same way but
    less (the ranges do not turn), with a position shift set by the scanners' lever arms. A
    station where the localizer dropped an observation as an outlier in one run only is not
    comparable."""
    from twin.budget.evaluate import maps_for
    from twin.core.localizer import Localizer
    from twin.core.trilateration import refine_pose
    from twin.sim.simulation import Simulation
    from twin.sweep.static import SCAN_STREAM
    from twin.world.localization import localizer_config

    t = (ScannerTerms(range_offset_m=value) if kind == "range_offset_m"
         else ScannerTerms(mount_error=(0.0, 0.0, value)))
    # a mount yaw moves the beams: other beams, other noise; with 0.1 mm range noise the
    # difference is geometry (range offsets keep the beams: the same noise cancels)
    base = paper_world if kind == "range_offset_m" else quiet(paper_world)
    w = replace(base, imperfections=Imperfections(scanners=tuple((n, t) for n in scanners)))
    # the marginal weighting, as for the mount offsets above (the prediction solves with the
    # same weights: both see the map without its joint covariance)
    lm = replace(maps_for(base, 1)["optimized"], cov_joint=None)
    col = 1 if kind == "range_offset_m" else 5
    stations = (0, 3, 4, 8, 9)  # S1, S4, S5, S9, S10
    runs = []
    for world in (base, w):
        out = []
        with Simulation(world, threads=False) as sim:
            cfg = localizer_config(base, lm)
            # the same weights in both runs: the measured range-noise scale
            # (twin.core.range_noise) depends on each run's beams (here at 0.1 mm nominal
            # noise, below the wire format's 1 mm rounding), the linear model does not
            cfg = replace(cfg, detection=replace(cfg.detection, noise_check=False))
            loc = Localizer(lm, sim.extrinsics(), cfg)
            for k in stations:
                st = paper_world.stations[k]
                sim.walls.set_all(0)
                for j in range(k):  # the walls standing on arrival at station k
                    sim.walls.set_layers(paper_world.stations[j].unit,
                                         paper_world.walls.n_layers)
                sim.set_base_pose((*st.xy, st.yaw_rad))
                rng = np.random.default_rng(
                    np.random.SeedSequence(1, spawn_key=(SCAN_STREAM, k, k)))
                scans = sim.scan(rng)
                est = loc.localize(scans)
                out.append((est, loc.observations(scans, est.pose), sum(
                    r.n_used for r in est.scanners)))
        runs.append(out)
    checked = 0
    for (e0, obs, n0), (e1, _, n1) in zip(*runs, strict=True):
        if n0 != n1 or n0 != len(obs):
            continue
        T = e0.pose
        G, names = bias_jacobian(obs, T)
        b = np.zeros(G.shape[1])
        for n in scanners:
            b[col + 5 * names.index(n)] = value
        # the observations moved by G b, solved with the localizer's own weights (a reflector
        # seen by both scanners shares its map error: full W, not the block diagonal)
        moved = replace(obs, z=obs.z + (G @ b).reshape(-1, 2))
        pred = (refine_pose(moved, T, map_cov=lm.cov_xy).T_map_base
                - refine_pose(obs, T, map_cov=lm.cov_xy).T_map_base)
        got = e1.pose - T
        got[2] = float(wrap_angle(got[2]))
        # 1 mm / 0.01 deg: the circle fits of shifted or moved beams (other noise on other
        # beams for a mount yaw); the shifts are several mm
        np.testing.assert_allclose(got[:2], pred[:2], atol=0.001)
        assert got[2] == pytest.approx(pred[2], abs=math.radians(0.01))
        if kind == "mount_yaw":  # the base turns the same way (less: the ranges resist)
            assert 0.0 < got[2] / value < 1.0
        checked += 1
    assert checked >= 3


def test_cli_writes_csv_and_png(tmp_path: Path) -> None:
    out = tmp_path / "b"
    rc = main(["budget", "--world", str(ROOT / "worlds" / "paper_workshop.yaml"),
               "--preset", "datasheet", "--sources", "mount,range_bias", "--out", str(out)])
    assert rc == 0
    rows = list(csv.DictReader((out / "budget.csv").open()))
    assert [r["case"] for r in rows] == ["all", "only:mount", "only:range_bias",
                                         "without:mount", "without:range_bias", "none"]
    assert {"case", "mean_error_m", "max_error_m"} <= set(rows[0])
    assert (out / "budget.png").stat().st_size > 1000
    ref = [v for v in json.loads((DATA / "ideal_static_errors_seed1.json").read_text()).values()
           if v is not None]
    none = rows[-1]
    assert float(none["mean_error_m"]) == pytest.approx(np.mean(ref), rel=1e-5)
    assert float(none["max_error_m"]) == pytest.approx(np.max(ref), rel=1e-5)
    assert float(rows[0]["mean_error_m"]) > float(none["mean_error_m"])


def test_cli_rejects_unknown_sources(tmp_path: Path, capsys) -> None:
    rc = main(["budget", "--world", str(ROOT / "worlds" / "paper_workshop.yaml"),
               "--sources", "gremlins", "--out", str(tmp_path / "b")])
    assert rc == 2
    assert "--sources: gremlins: one of" in capsys.readouterr().err
    assert not (tmp_path / "b" / "budget.csv").exists()


def test_datasheet_nees_over_independent_maps() -> None:
    """Issue 11 item 2: with the datasheet preset the mean NEES of the station estimates
    (x, y, yaw: dimension 3) over 8 independent surveyed maps and robots of the tolerance class
    lies within what consistent covariances give (chi2 bound of that mean, p = 0.001: the
    stations of one map share its error, so the bound is that of 8 samples, not 112) and in
    the issue's 0.5x-2x band. Without the map's cross-reflector covariance (before this fix)
    seeds 1-8 gave 10.6 even with the ideal preset."""
    from twin.budget.nees import DIM, chi2_mean_bounds, station_nees
    from twin.world import load_world

    w = load_world(ROOT / "worlds" / "paper_workshop.yaml", preset="datasheet")
    r = station_nees(w, range(1, 9))
    lo, hi = chi2_mean_bounds(8)
    assert r.n_stations >= 8 * 12
    assert max(lo, DIM / 2) <= r.mean <= min(hi, 2 * DIM), r.per_seed
