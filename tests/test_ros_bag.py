"""ROS 2 bags: a short mission recorded with rosbags, decoded by a second library (mcap +
mcap-ros2-support), read by evo, and replayed through the estimator.

Mission: paper world, seed 1, stations S1 and S2, fast printing, 720 beams at 10 Hz (the reduced
CI setting of tests/test_mission.py).
"""

from __future__ import annotations

import dataclasses
import math
import os
import subprocess
import sys
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from conftest import reduced_paper_site

pytest.importorskip("rosbags")

from twin.core.landmarks import LandmarkMap  # noqa: E402
from twin.core.scan import Scan, ScannerExtrinsics  # noqa: E402
from twin.mission import MissionConfig, MissionResult  # noqa: E402
from twin.mission.bag import mission_recorder  # noqa: E402
from twin.mission.loop import mission_world, run_mission  # noqa: E402
from twin.mission.maps import survey_map  # noqa: E402
from twin.robot.observer import MissionObserver  # noqa: E402
from twin.ros import conventions as C  # noqa: E402
from twin.ros.replay_files import SCAN_COLUMNS, replay_bag  # noqa: E402
from twin.world import World  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SEED = 1
STATIONS = ("S1", "S2")


class Capture(MissionObserver):
    """What the mission told its observers, kept for comparison with the bag."""

    def __init__(self) -> None:
        self.odom: list[float] = []
        self.scans: list[tuple[float, list[Scan]]] = []
        self.estimates: list[tuple[float, np.ndarray]] = []
        self.events: list[tuple[float, str, str]] = []
        self.extrinsics: list[ScannerExtrinsics] = []
        self.fixed = False

    def on_mission_start(self, t_s: float, landmarks: LandmarkMap,
                 extrinsics: Any) -> None:
        self.extrinsics = list(extrinsics)

    def on_odometry(self, t_s: float, v: Any, wz: float, dt: float) -> None:
        self.odom.append(t_s)

    def on_scans(self, t_s: float, scans: Any) -> None:
        self.scans.append((t_s, list(scans)))

    def on_estimate(self, t_s: float, pose: Any, cov: Any, status: str) -> None:
        # what the bag holds: fixes and the filter after the first one (the recorder's rule)
        if status in ("lost", "ambiguous") or (status == "tracking" and not self.fixed):
            return
        self.fixed = True
        self.estimates.append((t_s, np.array(pose, float)))

    def on_event(self, t_s: float, station: str, kind: str, detail: str) -> None:
        self.events.append((t_s, station, kind))


@dataclasses.dataclass
class Recorded:
    world: World
    landmarks: LandmarkMap
    bag: Path
    live: Capture
    cfg: MissionConfig
    result: MissionResult


@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory) -> Recorded:
    world, lm = reduced_paper_site(SEED)
    # a fixed 20 mm print gate: the bag must hold a printed wall (/walls), and S1's PL (12.2 mm
    # with the measured range noise, twin.core.range_noise) sits at its DIN 12 mm gate
    cfg = MissionConfig(fast_print=True, station_order=STATIONS, print_tolerance_m=0.02)
    bag = tmp_path_factory.mktemp("bag") / "mission"
    rec = mission_recorder(bag, mission_world(world, cfg), cfg)
    live = Capture()
    result = run_mission(world, lm, cfg, SEED, progress=False, observers=[live, rec])
    return Recorded(world, lm, bag, live, cfg, result)


@pytest.fixture(scope="module")
def base_replay(recorded: Recorded, tmp_path_factory: pytest.TempPathFactory
                ) -> tuple[Any, dict[str, Any], Path]:
    """The recorded bag replayed as it is: (result, summary, output directory)."""
    out = tmp_path_factory.mktemp("replay")
    res, doc = replay_bag(recorded.bag, recorded.landmarks, out)
    return res, doc, out


def _mcap_messages(bag: Path) -> list[tuple[str, str, int, Any]]:
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    (path,) = sorted(bag.glob("*.mcap"))
    out = []
    with open(path, "rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        for schema, channel, message, decoded in reader.iter_decoded_messages():
            out.append((channel.topic, schema.name, message.log_time, decoded))
    return out


def _stamp(m: Any) -> int:
    return int(m.header.stamp.sec) * 1_000_000_000 + int(m.header.stamp.nanosec)


def test_second_library_decodes_every_topic(recorded: Recorded) -> None:
    msgs = _mcap_messages(recorded.bag)
    live = recorded.live
    names = [e.name for e in live.extrinsics]
    types = {t: s for t, s, _, _ in msgs}
    expected = {C.scan_topic(n): "sensor_msgs/msg/LaserScan" for n in names} | {
        "/odom": "nav_msgs/msg/Odometry", "/imu": "sensor_msgs/msg/Imu",
        "/tf": "tf2_msgs/msg/TFMessage", "/tf_static": "tf2_msgs/msg/TFMessage",
        "/pose_estimate": "geometry_msgs/msg/PoseWithCovarianceStamped",
        "/ground_truth/pose": "geometry_msgs/msg/PoseStamped",
        "/reflectors": "visualization_msgs/msg/MarkerArray",
        "/detections": "visualization_msgs/msg/MarkerArray",
        "/walls": "visualization_msgs/msg/MarkerArray", "/events": "std_msgs/msg/String",
        "/clock": "rosgraph_msgs/msg/Clock"}
    assert types == expected
    counts = Counter(t for t, _, _, _ in msgs)
    n_ticks, n_inst = len(live.odom), len(live.scans)
    for n in names:
        assert counts[C.scan_topic(n)] == n_inst
    for t in ("/odom", "/imu", "/tf", "/ground_truth/pose", "/clock"):
        assert counts[t] == n_ticks
    assert counts["/pose_estimate"] == len(live.estimates)
    assert counts["/events"] == len(live.events)
    assert counts["/walls"] == sum(k == "printed" for _, _, k in live.events)
    assert counts["/tf_static"] == counts["/reflectors"] == 1
    # stamps: the simulation clock, the same in the header and as the bag's log time
    by_topic: dict[str, list[tuple[int, Any]]] = {}
    for t, _, log_ns, m in msgs:
        by_topic.setdefault(t, []).append((log_ns, m))
    tick_ns = [C.stamp_ns(t) for t in live.odom]
    for t in ("/odom", "/imu", "/ground_truth/pose"):
        assert [ns for ns, _ in by_topic[t]] == tick_ns
        assert [_stamp(m) for _, m in by_topic[t]] == tick_ns
    for ns, m in by_topic["/tf"]:
        assert all(_stamp(tf) == ns for tf in m.transforms)
        frames = {(tf.header.frame_id, tf.child_frame_id) for tf in m.transforms}
        assert {("odom", "base_link"), ("world", "base_link_truth")} <= frames
    assert ("map", "odom") in {(tf.header.frame_id, tf.child_frame_id)
                               for tf in by_topic["/tf"][-1][1].transforms}
    est_ns = [C.stamp_ns(t) for t, _ in live.estimates]
    assert [_stamp(m) for _, m in by_topic["/pose_estimate"]] == est_ns
    for (_, m), (_, pose) in zip(by_topic["/pose_estimate"], live.estimates, strict=True):
        assert m.header.frame_id == "map"
        q = m.pose.pose.orientation
        np.testing.assert_allclose(
            [m.pose.pose.position.x, m.pose.pose.position.y,
             C.quaternion_yaw(q.x, q.y, q.z, q.w)], pose, atol=1e-12)
    statics = {tf.child_frame_id: tf for tf in by_topic["/tf_static"][0][1].transforms}
    assert statics["map"].header.frame_id == "world"
    for e in live.extrinsics:
        tf = statics[e.name]
        assert tf.header.frame_id == "base_link"
        r = tf.transform.rotation
        np.testing.assert_allclose([tf.transform.translation.x, tf.transform.translation.y,
                                    C.quaternion_yaw(r.x, r.y, r.z, r.w)], e.T_base_scanner,
                                   atol=1e-12)


def test_laser_scans_carry_the_live_scans(recorded: Recorded) -> None:
    """Fields as the R2000 driver fills them; ranges and amplitudes bit for bit."""
    sc = mission_world(recorded.world, recorded.cfg).scanner
    msgs = [(t, m) for t, _, _, m in _mcap_messages(recorded.bag) if t.endswith("/scan")]
    live = {(C.stamp_ns(t), s.scanner): s for t, scans in recorded.live.scans for s in scans}
    assert len(msgs) == len(live)
    for topic, m in msgs:
        s = live[(_stamp(m), m.header.frame_id)]
        assert topic == C.scan_topic(s.scanner)
        n = len(m.ranges)
        assert n == sc.samples == len(m.intensities)
        np.testing.assert_allclose(m.angle_increment, 2 * math.pi / n, rtol=1e-7)  # float32
        np.testing.assert_allclose(m.scan_time, 1.0 / sc.rate_hz, rtol=1e-7)
        np.testing.assert_allclose(m.time_increment, 1.0 / sc.rate_hz / n, rtol=1e-7)
        assert (m.range_min, m.range_max) == (np.float32(sc.range_min_m),
                                              np.float32(sc.range_max_m))
        r = np.asarray(m.ranges, np.float64)
        hit = np.isfinite(s.ranges_m)
        assert np.array_equal(r[hit], s.ranges_m[hit])  # exact: mm in float32
        assert np.all(np.isposinf(r[~hit]))  # REP-117: no return
        inten = np.asarray(m.intensities, np.float64)
        assert np.array_equal(inten[hit], s.intensity[hit])
        assert np.all((inten[hit] >= 32) & (inten[hit] <= 4095)) and np.all(inten[~hit] == 0)
        # angles: CCW from the scanner's +x, beam i at angle_min + i * increment
        a = m.angle_min + np.arange(n) * np.float64(m.angle_increment)
        np.testing.assert_allclose(np.exp(1j * a), np.exp(1j * s.angles_rad), atol=1e-5)


@pytest.mark.numeric
def test_replay_reproduces_the_live_estimates(recorded: Recorded, base_replay: Any) -> None:
    res, doc, out = base_replay
    assert res.followed_resets
    live = {C.stamp_ns(t): p for t, p in recorded.live.estimates}  # the last of each instant
    first_fix = min(C.stamp_ns(t) for t, _, k in recorded.live.events if k == "reset")
    got = {round(t * 1e9): row[1:] for t, *row in res.traj.tolist() for row in [(t, *row)]}
    keys = [k for k in live if k >= first_fix]
    assert keys and set(keys) <= set(got)
    d = np.array([np.asarray(got[k]) - live[k] for k in keys])
    d[:, 2] = np.angle(np.exp(1j * d[:, 2]))
    # the replay is the live estimator: the same code on the same inputs in the same process,
    # so only rounding could part them (none is expected; 1e-9 m is a million times below the
    # map's millimetres, and a different decision anywhere, e.g. a station measurement taken
    # for the estimate, shows as 1e-4 m or more)
    assert np.max(np.hypot(d[:, 0], d[:, 1])) <= 1e-9
    assert np.max(np.abs(d[:, 2])) <= 1e-9
    assert doc["max_difference_to_recorded_m"] <= 1e-9
    tum = np.loadtxt(out / "traj_est.tum")
    np.testing.assert_allclose(tum[:, 1:3], res.traj[:, 1:3], atol=1e-12)
    lines = (out / "scans.csv").read_text().splitlines()
    assert tuple(lines[0].split(",")) == SCAN_COLUMNS
    assert len(lines) == 1 + len(recorded.live.scans)
    assert (out / "errors.csv").is_file()
    # the replay's own errors against the bag's truth, while driving and measuring: the
    # station tolerance of the paper's application (1 cm, MissionConfig.arrival.pos_tol_m) x 3
    assert doc["mean_error_m"] < 3 * recorded.cfg.arrival.pos_tol_m


@pytest.mark.numeric
def test_live_and_replayed_tum_write_the_same_estimate(recorded: Recorded, base_replay: Any,
                                                       tmp_path: Path) -> None:
    """The estimate of an instant is the filter's last one (after a reset at that instant):
    the live traj_est.tum (decimated to traj_hz) and the replay's hold the same line at every
    instant they share, the filter-reset instants included."""
    from twin.mission.report import write_mission

    write_mission(recorded.result, tmp_path / "live")
    res, _, out = base_replay

    def lines(p: Path) -> dict[int, str]:
        return {round(float(t) * 1e9): rest
                for t, rest in (ln.split(" ", 1) for ln in p.read_text().splitlines())}

    live, rep = lines(tmp_path / "live" / "traj_est.tum"), lines(out / "traj_est.tum")
    first_fix = min(C.stamp_ns(t) for t, _, k in recorded.live.events if k == "reset")
    shared = sorted(k for k in rep if k >= first_fix)
    resets = {C.stamp_ns(t) for t, _, k in recorded.live.events if k == "reset"}
    # scans at 10 Hz driving and 2 Hz printing fall on the 10 Hz trajectory samples
    assert set(shared) <= set(live)
    assert resets & set(shared), "no filter reset on the trajectory's samples"
    # the same process runs both: the same bits, so the same text (full precision)
    assert [live[k] for k in shared] == [rep[k] for k in shared]


def test_evo_reads_the_bag(recorded: Recorded, tmp_path: Path) -> None:
    """evo's Python API and its ``evo_traj bag2`` command read the estimate and the truth
    (evo's /tf reader needs tf2_py, a ROS package; the truth is on its own topic too)."""
    from evo.tools import file_interface
    from rosbags.rosbag2 import Reader

    with Reader(recorded.bag) as reader:
        est = file_interface.read_bag_trajectory(reader, "/pose_estimate")
        truth = file_interface.read_bag_trajectory(reader, "/ground_truth/pose")
    assert est.num_poses == len(recorded.live.estimates)
    assert truth.num_poses == len(recorded.live.odom)
    np.testing.assert_allclose(est.timestamps, [t for t, _ in recorded.live.estimates],
                               atol=1e-9)
    np.testing.assert_allclose(est.positions_xyz[:, :2],
                               [p[:2] for _, p in recorded.live.estimates], atol=1e-12)
    evo_traj = Path(sys.executable).with_name("evo_traj")
    if not evo_traj.exists():
        pytest.skip("evo_traj not installed beside this interpreter")
    env = {**os.environ, "HOME": str(tmp_path), "MPLBACKEND": "Agg"}
    subprocess.run([str(evo_traj), "bag2", str(recorded.bag), "/pose_estimate",
                    "/ground_truth/pose", "--save_as_tum"], cwd=tmp_path, env=env, check=True,
                   capture_output=True, timeout=300)
    tum = np.loadtxt(tmp_path / "pose_estimate.tum")
    assert tum.shape == (len(recorded.live.estimates), 8)
    np.testing.assert_allclose(tum[:, 1:3], est.positions_xyz[:, :2], atol=1e-6)


def _copy_bag(src: Path, dst: Path, keep: Any) -> None:
    """Copy a twin bag message by message (raw CDR) where ``keep(topic, ns)``."""
    from rosbags.highlevel import AnyReader
    from rosbags.rosbag2 import StoragePlugin, Writer

    from twin.ros.bagread import Bag
    from twin.ros.messages import TYPESTORE

    custom = Bag(src).custom()
    w = Writer(dst, version=9, storage_plugin=StoragePlugin.MCAP)
    w.open()
    conns: dict[int, Any] = {}
    with AnyReader([src]) as r:
        for c in r.connections:
            conns[c.id] = w.add_connection(c.topic, c.msgtype, typestore=TYPESTORE)
        for c, ns, raw in r.messages():
            if keep(c.topic, ns):
                w.write(conns[c.id], ns, raw)
    if custom is not None:
        w.set_custom_data(C.CUSTOM_KEY, custom)
    w.close()


DROP_S = (1.0, 4.0)  # a stretch of the first drive (S1 is reached at ~7 s, printing from ~8 s)


def test_dropped_scanner_degrades_and_recovers(recorded: Recorded, base_replay: Any,
                                               tmp_path: Path) -> None:
    from twin.ros.replay import ReplayConfig

    gone = recorded.live.extrinsics[-1].name
    lo, hi = (C.stamp_ns(t) for t in DROP_S)
    cut = tmp_path / "cut"
    _copy_bag(recorded.bag, cut,
              lambda topic, ns: not (topic == C.scan_topic(gone) and lo <= ns < hi))
    base = base_replay[0]
    res, doc = replay_bag(cut, recorded.landmarks, tmp_path / "cut_replay")
    age = ReplayConfig().max_scan_age_s
    assert len(res.rows) == len(base.rows)

    def rows(r: Any, t0: float, t1: float) -> list[Any]:
        return [x for x in r.rows if t0 <= x.t_s < t1]

    def stale(x: Any) -> bool:
        return any(r.startswith(f"{gone}: no scan") for r in x.reasons)

    # with both scanners the stretch has no stale-scanner reason ...
    assert not any(stale(x) for x in rows(base, 0.0, DROP_S[1] + 2.0))
    # ... without the scanner: degraded once it is silent longer than the scan-age limit
    gap = rows(res, DROP_S[0] + age + 0.05, DROP_S[1])
    assert gap and all(x.status == "degraded" and stale(x) for x in gap)
    assert all(gone not in x.scanners for x in rows(res, *DROP_S))
    # ... and recovered when its scans are back: no stale reason, and after the filter has
    # re-converged (0.5 s, five scans) the status of the recording with both scanners
    assert not any(stale(x) for x in rows(res, DROP_S[1], math.inf))
    after = [(x.status, y.status) for x, y in zip(res.rows, base.rows, strict=True)
             if DROP_S[1] + 0.5 <= x.t_s < DROP_S[1] + 2.0]
    assert after and all(a == b for a, b in after)
    # the other scanner keeps the estimate within the station tolerance x 3 (as above)
    truth = {round(t * 1e9): p for t, *p in res.truth.tolist()}
    err = [math.dist(x.pose[:2], truth[round(x.t_s * 1e9)][:2])
           for x in rows(res, *DROP_S)]
    assert max(err) < 3 * recorded.cfg.arrival.pos_tol_m


@pytest.mark.numeric
def test_replay_reads_ros1(recorded: Recorded, base_replay: Any, tmp_path: Path) -> None:
    """The same recording converted to a ROS 1 bag (rosbags' converter; the metadata with the
    odometry period is a rosbag2 feature and is lost, so dt comes from the stamps)."""
    from rosbags.convert.converter import convert

    ros1 = tmp_path / "mission.bag"
    markers = ["/reflectors", "/detections", "/walls"]  # Marker differs between ROS 1 and 2
    convert([recorded.bag], ros1, "sqlite3", 9, None, "file", None, None, markers, [], [], [])
    res, doc = replay_bag(ros1, recorded.landmarks, tmp_path / "r1")
    ref = base_replay[0]
    assert res.followed_resets and len(res.traj) == len(ref.traj)
    # whole-nanosecond stamps: dt within 1 ns of the period, 0.5 m/s x 1 ns per tick, far
    # below a micrometre over the run
    np.testing.assert_allclose(res.traj[:, 1:3], ref.traj[:, 1:3], atol=1e-6)
    assert doc["max_difference_to_recorded_m"] < 1e-6


def test_foxglove_layout_names_the_bag_topics(recorded: Recorded) -> None:
    """docs/foxglove_layout.json is valid JSON and shows only topics the bag has."""
    import json

    from twin.ros.bagread import Bag

    doc = json.loads((ROOT / "docs" / "foxglove_layout.json").read_text())
    panel = doc["configById"]["3D!twin"]
    with Bag(recorded.bag) as bag:
        topics = set(bag.types)
    assert set(panel["topics"]) <= topics
    assert {C.scan_topic(e.name) for e in recorded.live.extrinsics} <= set(panel["topics"])
    frames = {k.removeprefix("frame:") for k in panel["transforms"]}
    assert {"map", "base_link", "base_link_truth"} | {e.name for e in recorded.live.extrinsics} \
        <= frames
    plotted = {p["value"].split(".")[0] for p in doc["configById"]["Plot!error"]["paths"]}
    assert plotted <= topics


@pytest.mark.parametrize("yaw", [0.0, 0.3, -2.9])
def test_templates_give_the_bytes_of_rosbags(yaw: float) -> None:
    """The recorder's template serialization equals rosbags' own for every frequent message."""
    from twin.core.geometry import wrap_angle
    from twin.ros import messages as M
    from twin.ros.ticks import EstimateMessages, ScanMessages, TickMessages

    rng = np.random.default_rng(7)
    ns = 3_141_592_653_589
    T, U, V = (1.5, -2.25, yaw), (4.0, 5.0, -yaw), (0.1, 0.2, 0.5 * yaw)
    t = TickMessages(0.002)

    def ref(msg: Any, typ: str) -> bytes:
        return bytes(M.TYPESTORE.serialize_cdr(msg, typ))

    assert t.odometry(ns, T, (0.1, -0.02), 0.05) == ref(
        M.odometry(ns, T, (0.1, -0.02), 0.05, "odom", "base_link"), M.ODOMETRY)
    assert t.gyro(ns, 0.05) == ref(M.imu(ns, 0.05, "base_link", 0.002), M.IMU)
    tfs = [M.transform(ns, "odom", "base_link", T), M.transform(ns, "world", "base_link_truth", U)]
    assert t.transforms(ns, T, U, None) == ref(M.tf_message(tfs), M.TF_MESSAGE)
    tfs.append(M.transform(ns, "map", "odom", V))
    assert t.transforms(ns, T, U, V) == ref(M.tf_message(tfs), M.TF_MESSAGE)
    assert t.truth_pose(ns, U) == ref(M.pose_stamped(ns, "world", U), M.POSE)
    n = 720
    r = np.round(rng.uniform(0.2, 30.0, n), 3).astype(np.float32).astype(float)
    r[::7] = np.nan
    i = np.round(rng.uniform(32, 4095, n))
    i[np.isnan(r)] = np.nan
    s = Scan("scanner_x", 1.0, np.asarray(wrap_angle(np.arange(n) * 2 * np.pi / n)), r, i,
             i > 1200, np.zeros(n, bool), np.zeros(3))
    assert ScanMessages(s, 10.0, 0.1, 30.0).serialize(ns, s) == ref(
        M.laser_scan(s, ns, 10.0, 0.1, 30.0), M.LASER_SCAN)
    P = rng.normal(size=(3, 3))
    P = P @ P.T
    assert EstimateMessages().serialize(ns, T, P) == ref(M.pose_with_cov(ns, "map", T, P),
                                                         M.POSE_COV)


def test_replay_with_calibration_file(recorded: Recorded, base_replay: Any,
                                      tmp_path: Path) -> None:
    """Mounts from docs/examples/calibration.yaml (given to 1e-6 rad / 0.1 mm) instead of
    /tf_static: the same estimates within the mount rounding (1e-6 rad x 30 m range = 3e-5 m,
    margin x3)."""
    res, _ = replay_bag(recorded.bag, recorded.landmarks, tmp_path / "cal",
                        calibration=ROOT / "docs" / "examples" / "calibration.yaml")
    np.testing.assert_allclose(res.traj[:, 1:3], base_replay[0].traj[:, 1:3], atol=1e-4)


@pytest.mark.parametrize("text, key", [
    ("scanners: [{name: a, mount: [1, 2]}]", "scanners[0].mount"),
    ("repeat_count: 0", "repeat_count"),
    ("thresold: 1200", "thresold"),
])
def test_bad_calibration_is_one_line(recorded: Recorded, tmp_path: Path, text: str,
                                     key: str, capsys: pytest.CaptureFixture[str]) -> None:
    from twin.cli.main import main

    cal = tmp_path / "cal.yaml"
    cal.write_text(text + "\n")
    mapfile = tmp_path / "map.yaml"
    _write_map(recorded, mapfile)
    rc = main(["replay", str(recorded.bag), "--map", str(mapfile), "--calibration", str(cal),
               "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and len(err.splitlines()) == 1
    assert f"{cal}: {key}:" in err
    assert not (tmp_path / "out").exists()


def _write_map(recorded: Recorded, path: Path) -> None:
    from twin.tools.mapfile import write_map

    w = recorded.world
    write_map(path, survey_map(w, SEED), {r.id: r.diameter_m for r in w.reflectors})


@pytest.mark.numeric
def test_replay_cli(recorded: Recorded, tmp_path: Path,
                    capsys: pytest.CaptureFixture[str]) -> None:
    from twin.cli.main import main

    mapfile = tmp_path / "map.yaml"
    _write_map(recorded, mapfile)
    out = tmp_path / "out"
    assert main(["replay", str(recorded.bag), "--map", str(mapfile), "--out", str(out)]) == 0
    text = capsys.readouterr().out
    line = next(t for t in text.splitlines() if t.startswith("largest difference"))
    assert float(line.split(":")[1].split()[0]) <= 1e-9
    assert {p.name for p in out.iterdir()} == {"traj_est.tum", "scans.csv", "errors.csv",
                                               "summary.json"}
    rc = main(["replay", str(recorded.bag), "--map", str(mapfile), "--odom-topic", "/nope",
               "--out", str(tmp_path / "o2")])
    assert rc == 2 and "--odom-topic: /nope:" in capsys.readouterr().err
