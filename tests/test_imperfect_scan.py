"""The imperfect scanner emulation: each term moves the scans as its geometry says, the ideal
preset keeps its golden scans bit for bit (no imperfection term leaks into the ideal path)."""

from __future__ import annotations

import json
import math
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from twin.core.deskew import deskew
from twin.core.detection import DetectionConfig, detect_batch
from twin.core.geometry import compose, inverse, rot2
from twin.sim.simulation import Simulation
from twin.world.imperfections import Imperfections, ScannerModel, ScannerTerms, SiteTerms

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "scripts"))
from golden_ideal import SCAN_CASES, SCAN_SEED, ideal_scan_digests  # noqa: E402

DATA = Path(__file__).resolve().parent / "data"
FL, RR = "scanner_front_left", "scanner_rear_right"
DET = DetectionConfig()


@pytest.mark.numeric
def test_ideal_scans_bit_identical_to_golden(paper_world) -> None:
    """Golden digests (scripts/golden_ideal.py, seed 11). They were first recorded with the
    code before imperfections (commit b215c3e) and held bit for bit through the imperfection
    model; regenerated once, deliberately, when both scanner paths began to output the R2000's
    wire format (whole millimetres, integer amplitudes: twin/sim/r2000_output.py), and once
    when the digest dropped the unrounded truth pose (host-dependent last bits: checked here by
    geometry instead). The rounded fields hold bit for bit on any host."""
    ref = json.loads((DATA / "ideal_scan_sha256.json").read_text())
    got = ideal_scan_digests(paper_world)
    assert got == ref
    with Simulation(paper_world, threads=False) as sim:
        mounts = {e.name: e.T_base_scanner for e in sim.extrinsics()}
        for sid, printed in SCAN_CASES:
            st = paper_world.station(sid)
            sim.set_base_pose((*st.xy, st.yaw_rad))
            sim.walls.set_all(printed)
            for s in sim.scan(np.random.default_rng(SCAN_SEED)):
                assert s.beam_time_s is None
                # the scanner's truth pose is the base pose composed with its mount: MuJoCo's
                # kinematics, exact up to rounding (1e-15 m on 10 m; 1e-9 is far above it)
                want = compose((*st.xy, st.yaw_rad), mounts[s.scanner])
                np.testing.assert_allclose(s.pose_world[:2], want[:2], rtol=0, atol=1e-9)
                assert abs(math.remainder(s.pose_world[2] - want[2], 2 * math.pi)) < 1e-9


def scans_with(world, imp: Imperfections, sid: str = "S1", seed: int = 3,
               twist_world: tuple[float, float, float] | None = None, noise: bool = False):
    """Scans at a station. Without ``noise`` the ranges are exact: a known-radius circle fit
    to exact surface points returns the exact centre, so the geometry is tested to ~1e-4 m."""
    sc = world.scanner if noise else replace(
        world.scanner, range_sigma_m=0.0, intensity=replace(world.scanner.intensity,
                                                            noise_rel=0.0))
    w = replace(world, imperfections=imp, scanner=sc)
    with Simulation(w, threads=False) as sim:
        st = w.station(sid)
        sim.set_base_pose((*st.xy, st.yaw_rad))
        sim.walls.set_all(0)
        if twist_world is not None:
            sim.data.qvel[sim.base_dof] = twist_world
        return sim.scan(np.random.default_rng(seed)), {e.name: np.array(e.T_base_scanner)
                                                        for e in sim.extrinsics()}


def centres(scan) -> np.ndarray:
    """Detected reflector centres (range, bearing) in the scanner frame."""
    b = detect_batch([scan], DET)
    return np.stack([b.range_m, b.bearing_rad], axis=1)


def paired(a: np.ndarray, b: np.ndarray, gate_m: float = 0.5) -> list[tuple[int, int]]:
    pa = a[:, :1] * np.exp(1j * a[:, 1:])
    pb = b[:, :1] * np.exp(1j * b[:, 1:])
    d = np.abs(pa - pb.T)
    return [(i, int(np.argmin(d[i]))) for i in range(len(a)) if d[i].min() < gate_m]


def terms_only(name: str, t: ScannerTerms, **model) -> Imperfections:
    return Imperfections(scanner=ScannerModel(**model), scanners=((name, t),))


@pytest.mark.parametrize("dyaw_deg", [1.0, -0.5])
def test_mount_yaw_turns_the_bearings(paper_world, dyaw_deg: float) -> None:
    """True scanner turned by dyaw: every reflector's reported bearing is smaller by dyaw, so a
    reflector 10 m away is displaced by 10 m x 1 deg = 17.5 cm in the scanner frame."""
    dyaw = math.radians(dyaw_deg)
    ideal, _ = scans_with(paper_world, Imperfections())
    bent, _ = scans_with(paper_world, terms_only(FL, ScannerTerms(mount_error=(0, 0, dyaw))))
    a, b = centres(ideal[0]), centres(bent[0])
    pairs = paired(a, b, gate_m=0.3)
    assert len(pairs) >= 3
    for i, j in pairs:
        # exact ranges: the fit's centre is exact up to its stopping step (1e-3 m tolerance)
        assert b[j, 1] - a[i, 1] == pytest.approx(-dyaw, abs=2e-4)
        assert b[j, 0] == pytest.approx(a[i, 0], abs=0.001)
        shift = abs(a[i, 0] * np.exp(1j * a[i, 1]) - b[j, 0] * np.exp(1j * b[j, 1]))
        assert shift == pytest.approx(2 * a[i, 0] * math.sin(abs(dyaw) / 2), abs=0.002)
    # the other scanner is untouched
    np.testing.assert_allclose(centres(bent[1]), centres(ideal[1]), atol=1e-12)


def test_mount_offset_moves_the_base_frame_centres(paper_world) -> None:
    d = np.array([0.05, -0.03])
    ideal, ext = scans_with(paper_world, Imperfections())
    moved, _ = scans_with(paper_world, terms_only(RR, ScannerTerms(mount_error=(*d, 0.0))))
    T = ext[RR]

    def base_pts(c):
        return T[:2] + (c[:, :1] * np.exp(1j * (c[:, 1:] + T[2]))).view(float).reshape(-1, 2)

    pa, pb = base_pts(centres(ideal[1])), base_pts(centres(moved[1]))
    for i, j in paired(centres(ideal[1]), centres(moved[1]), gate_m=0.3):
        # the scanner really stands at nominal + d: seen from the nominal pose, -d
        np.testing.assert_allclose(pb[j] - pa[i], -d, atol=0.0015)


@pytest.mark.parametrize("offset, scale", [(0.03, 0.0), (-0.02, 0.0), (0.0, 0.002)])
def test_range_offset_and_scale(paper_world, offset: float, scale: float) -> None:
    ideal, _ = scans_with(paper_world, Imperfections(), noise=True)
    biased, _ = scans_with(paper_world, terms_only(FL, ScannerTerms(range_offset_m=offset,
                                                                    range_scale=scale)),
                           noise=True)
    a, b = centres(ideal[0]), centres(biased[0])
    pairs = paired(a, b)
    assert len(pairs) >= 3
    for i, j in pairs:  # same noise draws: the difference is the bias (circle fit: 1 mm)
        assert b[j, 0] - a[i, 0] == pytest.approx(offset + scale * a[i, 0], abs=0.001)


def test_tilted_poles_move_the_centre_at_scan_height(paper_world) -> None:
    """A pole tilted by t: the centre at the 0.4 m scan plane moves by 0.4 m x tan(t)."""
    from twin.sim.site import true_reflectors

    imp = Imperfections(site=SiteTerms(pole_tilt_rad=0.05, seed=4))
    w = replace(paper_world, imperfections=imp)
    truth = {r.id: r.centre_at(w.scanner.height_m) for r in true_reflectors(w)}
    for r in paper_world.reflectors:
        moved = float(np.linalg.norm(truth[r.id] - np.asarray(r.xy)))
        assert moved == pytest.approx(0.4 * math.tan(0.05), rel=1e-9)
    scans, _ = scans_with(paper_world, imp)
    xy = np.array(list(truth.values()))
    found = 0
    for s in scans:
        c = centres(s)
        p = compose(s.pose_world, [0, 0, 0])[:2] + (
            c[:, :1] * np.exp(1j * (c[:, 1:] + s.pose_world[2]))).view(float).reshape(-1, 2)
        for q in p:
            k = int(np.argmin(np.linalg.norm(xy - q, axis=1)))
            # detected at the tilted centre (2 cm off the foot); exact ranges: within 1.5 mm
            assert np.linalg.norm(xy[k] - q) < 0.0015
            found += 1
    assert found >= 4


@pytest.mark.parametrize("time_offset_s", [0.0, 0.01])
def test_motion_distortion_and_deskew(paper_world, time_offset_s: float) -> None:
    """Driving at 1 m/s and turning at 0.3 rad/s: the raw scan misplaces reflectors by up to
    v x 20 ms; de-skewed with the twist and the time offset they are back within 1 mm
    (36 cast origins per scan: at most 0.3 mm of origin error)."""
    imp = Imperfections(scanner=ScannerModel(per_beam_time=True),
                        scanner_defaults=ScannerTerms(time_offset_s=time_offset_s))
    tw = (1.0, 0.2, 0.3)
    scans, ext = scans_with(paper_world, imp, twist_world=tw)
    still, _ = scans_with(paper_world, Imperfections())
    st = paper_world.station("S1")
    v_base = rot2(-st.yaw_rad) @ np.array(tw[:2])
    worst_raw = 0.0
    for s, s0 in zip(scans, still, strict=True):
        assert s.beam_time_s is not None
        assert s.beam_time_s[-1] == 0.0
        assert s.beam_time_s[0] == pytest.approx(-(1 / 50) * (1 - 1 / 3600))
        # the robot is AT the station at the stamp; the still scan is the truth
        a = centres(s0)
        raw = centres(s)
        fixed = centres(deskew(s, (*v_base, tw[2]), ext[s.scanner], time_offset_s))
        for i, j in paired(a, fixed, gate_m=0.1):
            pa = a[i, 0] * np.exp(1j * a[i, 1])
            assert abs(fixed[j, 0] * np.exp(1j * fixed[j, 1]) - pa) < 0.001
        for i, j in paired(a, raw, gate_m=0.1):
            worst_raw = max(worst_raw, abs(raw[j, 0] * np.exp(1j * raw[j, 1])
                                           - a[i, 0] * np.exp(1j * a[i, 1])))
    assert worst_raw > 0.006  # the distortion is there before the de-skew


def test_footprint_mixes_edge_returns(paper_world) -> None:
    """A wide footprint: edge beams of a reflector return a weaker echo (partial cover)."""
    imp = Imperfections(scanner=ScannerModel(exit_diameter_m=0.02, divergence_rad=0.005))
    ideal, _ = scans_with(paper_world, Imperfections(), noise=True)
    wide, _ = scans_with(paper_world, imp, noise=True)
    for s0, s in zip(ideal, wide, strict=True):
        changed = np.isfinite(s.intensity) & np.isfinite(s0.intensity) & s0.flag
        ratio = s.intensity[changed] / s0.intensity[changed]
        # partial cover of the film lowers the echo of some flagged beams by at least 20 %
        assert (ratio < 0.8).sum() >= 2
        # interior beams keep their echo (same noise draws): most ratios stay 1
        assert np.median(ratio) == pytest.approx(1.0, abs=1e-9)


def test_dropouts_remove_returns(paper_world) -> None:
    ideal, _ = scans_with(paper_world, Imperfections())
    lossy, _ = scans_with(paper_world, Imperfections(scanner=ScannerModel(dropout_prob=0.1)))
    for s0, s in zip(ideal, lossy, strict=True):
        n0 = np.isfinite(s0.ranges_m).sum()
        lost = 1 - np.isfinite(s.ranges_m).sum() / n0
        assert lost == pytest.approx(0.1, abs=4 * math.sqrt(0.1 * 0.9 / n0))  # 4 sigma binomial


def test_nominal_extrinsics_stay_nominal(paper_world) -> None:
    """The localizer's extrinsics are the nominal mount whatever the true one is."""
    _, e0 = scans_with(paper_world, Imperfections())
    _, e1 = scans_with(paper_world, terms_only(FL, ScannerTerms(mount_error=(0.1, 0.1, 0.1))))
    for k in e0:
        np.testing.assert_allclose(e1[k], e0[k], atol=0)
    assert np.allclose(inverse(inverse(e0[FL])), e0[FL])
