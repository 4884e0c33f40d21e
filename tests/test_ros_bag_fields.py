"""ROS bag fields a newcomer's tools read (issue 31, issue 27 item 4): scanner frames at their
MJCF height, no pose that says more than it knows, /odom covariances from the odometry noise
model, /clock and the stamp epoch, MCAP chunk compression, and replay against a reference
trajectory file. Every bag is decoded with the second, independent library (mcap +
mcap-ros2-support).

Mission: paper world, seed 1, stations S1 and S2, fast printing, 720 beams at 10 Hz (the
reduced setting of tests/test_ros_bag.py), recorded at once by two recorders: the default one
(zstd chunks, simulation-time stamps) and one with an epoch and uncompressed chunks.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from conftest import reduced_paper_site

pytest.importorskip("rosbags")
pytest.importorskip("mcap_ros2")

from twin.core.geometry import compose  # noqa: E402
from twin.core.landmarks import LandmarkMap  # noqa: E402
from twin.mission import MissionConfig  # noqa: E402
from twin.mission.bag import mission_recorder  # noqa: E402
from twin.mission.loop import mission_world, run_mission  # noqa: E402
from twin.mission.maps import survey_map  # noqa: E402
from twin.mission.report import write_mission  # noqa: E402
from twin.mission.results import MissionResult  # noqa: E402
from twin.ros import conventions as C  # noqa: E402
from twin.ros.recorder import BagRecorder  # noqa: E402
from twin.world import World  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SEED = 1
STATIONS = ("S1", "S2")
EPOCH = "2026-12-22T10:00:00Z"
EPOCH_NS = 1_797_933_600 * 1_000_000_000  # date -u -d 2026-12-22T10:00:00Z +%s
# issue 27 item 4 / issue 31's check: no pose this far from the truth ...
FAR_M = 1.0
# ... with a standard deviation below this
SURE_M = 0.5


@dataclasses.dataclass
class Recorded:
    world: World
    landmarks: LandmarkMap
    cfg: MissionConfig
    result: MissionResult
    bag: Path  # default recorder: zstd chunks, simulation time
    bag_epoch: Path  # epoch-stamped, uncompressed
    msgs: dict[str, list[tuple[int, Any]]]  # topic -> (log time, decoded) of ``bag``


def _decode(bag: Path) -> dict[str, list[tuple[int, Any]]]:
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    (path,) = sorted(bag.glob("*.mcap"))
    out: dict[str, list[tuple[int, Any]]] = {}
    with open(path, "rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        for _, channel, message, decoded in reader.iter_decoded_messages():
            out.setdefault(channel.topic, []).append((message.log_time, decoded))
    return out


def _chunk_compression(bag: Path) -> set[str]:
    from mcap.reader import make_reader

    (path,) = sorted(bag.glob("*.mcap"))
    with open(path, "rb") as fh:
        summary = make_reader(fh).get_summary()
    assert summary is not None
    return {c.compression for c in summary.chunk_indexes}


@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory) -> Recorded:
    world, lm = reduced_paper_site(SEED)
    cfg = MissionConfig(fast_print=True, station_order=STATIONS)
    d = tmp_path_factory.mktemp("bags")
    mw = mission_world(world, cfg)
    rec = mission_recorder(d / "zstd", mw, cfg)
    plain = mission_recorder(d / "epoch", mw, cfg, C.epoch_ns(EPOCH))
    plain = BagRecorder(plain.path, dataclasses.replace(plain.cfg, compress=False), mw)
    result = run_mission(world, lm, cfg, SEED, progress=False, observers=[rec, plain])
    return Recorded(world, lm, cfg, result, rec.path, plain.path, _decode(rec.path))


def _stamp(m: Any) -> int:
    return int(m.header.stamp.sec) * 1_000_000_000 + int(m.header.stamp.nanosec)


def _planar(p: Any, q: Any) -> tuple[float, float, float]:
    return float(p.x), float(p.y), C.quaternion_yaw(q.x, q.y, q.z, q.w)


def _truth(r: Recorded) -> dict[int, tuple[float, float, float]]:
    return {_stamp(m): _planar(m.pose.position, m.pose.orientation)
            for _, m in r.msgs["/ground_truth/pose"]}


def _rotation(q: Any) -> np.ndarray:
    x, y, z, w = q.x, q.y, q.z, q.w
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def test_scanner_frames_at_their_mjcf_pose(recorded: Recorded) -> None:
    """/tf_static's base_link -> scanner is the compiled MuJoCo model's scanner site relative
    to the base body: position (z = the scan plane's 0.40 m), and the full rotation, so roll
    and pitch too (zero for the level MJCF mounts; an imperfection's tilt is the unknown truth,
    not the mount the robot believes)."""
    import mujoco

    from twin.sim.simulation import Simulation

    (_, msg), = recorded.msgs["/tf_static"]
    statics = {tf.child_frame_id: tf for tf in msg.transforms}
    sim = Simulation(mission_world(recorded.world, recorded.cfg))
    try:
        mujoco.mj_forward(sim.model, sim.data)
        base = mujoco.mj_name2id(sim.model, mujoco.mjtObj.mjOBJ_BODY, C.FRAME_BASE)
        R_wb = sim.data.xmat[base].reshape(3, 3)
        p_wb = sim.data.xpos[base]
        for s in sim.scanners:
            tf = statics[s.name]
            assert tf.header.frame_id == C.FRAME_BASE
            R_bs = R_wb.T @ sim.data.site_xmat[s.site_id].reshape(3, 3)
            p_bs = R_wb.T @ (sim.data.site_xpos[s.site_id] - p_wb)
            t = tf.transform.translation
            np.testing.assert_allclose([t.x, t.y, t.z], p_bs, atol=1e-9)
            np.testing.assert_allclose(_rotation(tf.transform.rotation), R_bs, atol=1e-9)
            np.testing.assert_allclose(t.z, recorded.world.scanner_for(s.name).height_m,
                                       atol=1e-12)
    finally:
        sim.close()


def _sigma_m(cov36: Any) -> float:
    c = np.asarray(cov36, float).reshape(6, 6)[:2, :2]
    return math.sqrt(max(float(np.linalg.eigvalsh(c).max()), 0.0))


def test_no_pose_message_says_more_than_it_knows(recorded: Recorded) -> None:
    """No /pose_estimate more than 1 m from the truth with a sigma below 0.5 m; map->odom only
    from a fix (every map->odom o odom->base_link within 1 m of the truth)."""
    truth = _truth(recorded)
    ests = recorded.msgs["/pose_estimate"]
    assert ests
    for _, m in ests:
        x, y, _ = _planar(m.pose.pose.position, m.pose.pose.orientation)
        tx, ty, _ = truth[_stamp(m)]
        err, sigma = math.hypot(x - tx, y - ty), _sigma_m(m.pose.covariance)
        assert err <= FAR_M or sigma >= SURE_M, (_stamp(m), err, sigma)
    n_map = 0
    for ns, m in recorded.msgs["/tf"]:
        tfs = {(tf.header.frame_id, tf.child_frame_id): tf.transform for tf in m.transforms}
        if ("map", "odom") not in tfs:
            continue
        n_map += 1
        a, b = tfs["map", "odom"], tfs["odom", "base_link"]
        T = compose(_planar(a.translation, a.rotation), _planar(b.translation, b.rotation))
        tx, ty, _ = truth[ns]
        assert math.hypot(T[0] - tx, T[1] - ty) <= FAR_M, ns
    assert n_map > 0.9 * len(recorded.msgs["/tf"])  # the localization is in /tf after the fix


def test_traj_est_starts_at_the_first_fix(recorded: Recorded, tmp_path: Path) -> None:
    """traj_est.tum holds no pose from before the mission's first fix (issue 27 item 4), so
    evo's maximum is the run's own: every pose within 1 m of the truth (a TUM line has no
    covariance, so no pose in it may be far off)."""
    r = recorded.result
    write_mission(r, tmp_path)
    est = np.loadtxt(tmp_path / "traj_est.tum")
    truth = np.loadtxt(tmp_path / "traj_truth.tum")
    assert len(est) == len(truth) and len(est) > 10
    np.testing.assert_array_equal(est[:, 0], truth[:, 0])
    assert np.max(np.hypot(*(est[:, 1:3] - truth[:, 1:3]).T)) <= FAR_M
    (t_reset, _), *_ = [(ns, m) for ns, m in recorded.msgs["/events"]
                        if '"kind": "reset"' in m.data]
    assert est[0, 0] >= t_reset * 1e-9 - 1e-9


def test_odom_covariances_from_the_noise_model(recorded: Recorded) -> None:
    """Twist covariance: the per-tick variances of MissionConfig.odometry (2 % of |v| + 2 mm/s
    per axis, twin/core/odometry.py) and of the gyro (2 mrad/s) on the diagonal; pose
    covariance: symmetric, positive semidefinite, zero at odom's origin and growing with the
    distance driven (the x/y variance after the whole mission, 1.7 m, above the one after
    0.5 m)."""
    o, g = recorded.cfg.odometry, recorded.cfg.gyro
    odo = recorded.msgs["/odom"]
    assert len(odo) > 100
    dist, d_prev, var_1m = 0.0, None, None
    for _, m in odo:
        tw = m.twist.twist
        tc = np.asarray(m.twist.covariance, float).reshape(6, 6)
        want = np.zeros((6, 6))
        want[0, 0] = (o.sigma_frac[0] * abs(tw.linear.x) + o.sigma_floor[0]) ** 2
        want[1, 1] = (o.sigma_frac[1] * abs(tw.linear.y) + o.sigma_floor[1]) ** 2
        want[5, 5] = g.sigma_rad_s ** 2
        np.testing.assert_allclose(tc, want, rtol=1e-12, atol=0.0)
        pc = np.asarray(m.pose.covariance, float).reshape(6, 6)
        np.testing.assert_array_equal(pc, pc.T)
        assert np.linalg.eigvalsh(pc).min() >= -1e-15
        p = m.pose.pose.position
        if d_prev is not None:
            dist += math.hypot(p.x - d_prev[0], p.y - d_prev[1])
        d_prev = (p.x, p.y)
        if var_1m is None and dist >= 0.5:
            var_1m = pc[0, 0] + pc[1, 1]
    assert var_1m is not None and dist > 1.0
    last = np.asarray(odo[-1][1].pose.covariance, float).reshape(6, 6)
    assert last[0, 0] + last[1, 1] > var_1m > 0.0
    assert last[5, 5] > 0.0


def test_clock_and_epoch(recorded: Recorded) -> None:
    """/clock ticks with the odometry; with --bag-epoch every stamp (headers, log time,
    /clock) is the epoch plus the simulation time of the default bag."""
    from twin.errors import InputError
    from twin.experiment.mission import bag_observers

    base = recorded.msgs
    clock = [(ns, int(m.clock.sec) * 1_000_000_000 + int(m.clock.nanosec))
             for ns, m in base["/clock"]]
    assert [a for a, _ in clock] == [b for _, b in clock] == [ns for ns, _ in base["/odom"]]
    assert clock[0][0] < 10**9  # default: simulation time from 0 (unchanged)
    ep = _decode(recorded.bag_epoch)
    assert set(ep) == set(base)
    for topic in ("/odom", "/clock", "/pose_estimate", "/tf_static", "/events"):
        assert [ns for ns, _ in ep[topic]] == [ns + EPOCH_NS for ns, _ in base[topic]]
    for topic in ("/odom", "/pose_estimate", "/ground_truth/pose"):
        assert [_stamp(m) for _, m in ep[topic]] == [_stamp(m) + EPOCH_NS for _, m in base[topic]]
    assert C.epoch_ns(EPOCH) == C.epoch_ns("2026-12-22T11:00:00+01:00") == EPOCH_NS
    for bad in ("2026-12-22T10:00:00", "yesterday", "2040-01-01T00:00:00Z"):
        with pytest.raises(InputError, match="--bag-epoch"):
            bag_observers(Path("/nonexistent/bag"), recorded.world, recorded.cfg, bad)


def test_chunks_zstd_compressed_and_smaller(recorded: Recorded) -> None:
    """The default bag's MCAP chunks are zstd (the other decoder reads them: the other tests
    decode this bag); the uncompressed recording of the same mission is larger."""
    assert _chunk_compression(recorded.bag) == {"zstd"}
    assert _chunk_compression(recorded.bag_epoch) == {""}
    size = [sum(p.stat().st_size for p in b.glob("*.mcap"))
            for b in (recorded.bag, recorded.bag_epoch)]
    assert size[0] < size[1]
    from rosbags.rosbag2 import Reader

    with Reader(recorded.bag) as r:  # rosbags itself reads the compressed bag
        assert sum(1 for _ in r.messages()) == sum(len(v) for v in recorded.msgs.values())


def test_templates_with_covariances_give_the_bytes_of_rosbags() -> None:
    from twin.ros import messages as M
    from twin.ros.ticks import TickMessages

    rng = np.random.default_rng(3)
    P = rng.normal(size=(3, 3))
    P = P @ P.T
    ns, T, var = 1_766_397_600_123_456_789, (1.5, -2.0, 0.7), (1e-4, 2e-5, 4e-6)
    t = TickMessages(0.002)
    got = t.odometry(ns, T, (0.2, 0.01), -0.05, P.ravel().tolist(), var)
    assert got == bytes(M.TYPESTORE.serialize_cdr(
        M.odometry(ns, T, (0.2, 0.01), -0.05, "odom", "base_link", P, var), M.ODOMETRY))
    assert t.clock(ns) == bytes(M.TYPESTORE.serialize_cdr(M.clock(ns), M.CLOCK))


REF_OFFSET_X_M = 0.1  # the reference is the truth moved by this: the errors show it


def _reference_file(recorded: Recorded, path: Path) -> np.ndarray:
    """The epoch bag's truth at every 10th tick (5 Hz, at every other 10 Hz scan instant)
    moved by REF_OFFSET_X_M, as TUM."""
    ref = np.array([(_stamp(m), *_planar(m.pose.position, m.pose.orientation))
                    for _, m in _decode(recorded.bag_epoch)["/ground_truth/pose"]][4::10])
    lines = ["# t x y z qx qy qz qw (a reference of base_link in map)"]
    for ns, x, y, yaw in ref.tolist():
        lines.append(f"{int(ns) // 10**9}.{int(ns) % 10**9:09d} {x + REF_OFFSET_X_M!r} {y!r} 0 "
                     f"0 0 {math.sin(0.5 * yaw)!r} {math.cos(0.5 * yaw)!r}")
    path.write_text("\n".join(lines) + "\n")
    return ref


def test_replay_against_a_reference_trajectory(recorded: Recorded, tmp_path: Path) -> None:
    """errors.csv and the summary from a TUM reference (epoch-stamped bag, 5 Hz reference,
    association within 5 ms: only the estimates at a reference tick count, against it)."""
    import csv
    import json

    from twin.ros.replay_files import replay_bag

    tum = tmp_path / "ref.tum"
    ref = _reference_file(recorded, tum)
    res, doc = replay_bag(recorded.bag_epoch, recorded.landmarks, tmp_path / "out",
                          reference=tum, reference_max_dt_s=0.005)
    info = doc["error_reference"]
    assert info["source"] == str(tum) and info["max_dt_s"] == 0.005
    assert 0 < info["n_associated"] < info["n_estimates"] == len(res.traj)
    by_ns = {int(ns): (x, y) for ns, x, y, _ in ref.tolist()}
    est = {round(t * 1e9, -3): (x, y) for t, x, y, _ in res.traj.tolist()}  # to the us
    with open(tmp_path / "out" / "errors.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == info["n_associated"]
    for r in rows:
        t_ns = round(float(r["t_s"]) * 1e9, -3)
        (ns,) = [k for k in by_ns if abs(k - t_ns) <= 5_000_000]
        x, y = est[t_ns]
        np.testing.assert_allclose([float(r["ex_m"]), float(r["ey_m"])],
                                   [x - by_ns[ns][0] - REF_OFFSET_X_M, y - by_ns[ns][1]],
                                   atol=1e-9)
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    np.testing.assert_allclose(summary["mean_error_m"],
                               np.mean([float(r["pos_error_m"]) for r in rows]), rtol=1e-12)
    # the epoch changes no estimate: the default bag's replay gives the same poses
    base, _ = replay_bag(recorded.bag, recorded.landmarks, tmp_path / "base")
    np.testing.assert_allclose(res.traj[:, 0] - EPOCH_NS * 1e-9, base.traj[:, 0], atol=1e-6)
    np.testing.assert_allclose(res.traj[:, 1:], base.traj[:, 1:], rtol=0, atol=1e-12)


@pytest.mark.parametrize("text,key", [("0 1 2 0 0 0 0 1\n1 2 3\n", "line 2"),
                                      ("0 1 2 0 0 0 0 0\n", "line 1"),
                                      ("# nothing\n", "<file>")])
def test_bad_reference_is_one_line(recorded: Recorded, tmp_path: Path, text: str, key: str,
                                   capsys: pytest.CaptureFixture[str]) -> None:
    from twin.cli.main import main
    from twin.tools.mapfile import write_map

    w = recorded.world
    mapfile = tmp_path / "map.yaml"
    write_map(mapfile, survey_map(w, SEED), {r.id: r.diameter_m for r in w.reflectors})
    tum = tmp_path / "ref.tum"
    tum.write_text(text)
    rc = main(["replay", str(recorded.bag), "--map", str(mapfile), "--reference", str(tum),
               "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and len(err.splitlines()) == 1 and f"{tum}: {key}:" in err
    assert not (tmp_path / "out").exists()
