"""Read any bag (ROS 1 ``.bag``, ROS 2 sqlite3 or MCAP) into the estimator's inputs.

``rosbags.highlevel.AnyReader`` deserializes with the definitions the bag carries. LaserScans
become :class:`~twin.core.scan.Scan` (REP-117: a range that is not finite or outside
``[range_min, range_max]`` is no return; the reflector flag is ``intensity >= threshold``;
``self_hit`` is all False and ``pose_world`` unknown: a real bag has neither). LaserScan's float32
angle fields are snapped to the exact full circle when the scan covers it (``n * increment`` =
2 pi within float32 precision), so the beam angles are the float64 angles the scanner used.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from rosbags.highlevel import AnyReader

from twin.core.geometry import wrap_angle
from twin.core.scan import Scan, ScannerExtrinsics
from twin.errors import InputError
from twin.ros import conventions as C

_FULL_TURN_TOL = 1e-5  # rad over the whole turn: float32 rounding of 2 pi / n times n
#: Largest bag read (bytes, the file or the ROS 2 directory's files). Assumption: a full
#: paper mission's bag is about 1 GB (README); 16 GiB is a day of missions, beyond which it is
#: not a recording of this robot (replay streams it, but it would run for hours).
MAX_BAG_BYTES = 16 * 1024**3
#: Largest single message deserialized (bytes). Assumption: the largest twin message is a
#: 25200-beam LaserScan (ranges and intensities as float32: 0.2 MB); 64 MiB leaves room for
#: other robots' point clouds and refuses a corrupt length before it is decoded.
MAX_MESSAGE_BYTES = 64 * 1024**2


def bag_bytes(path: Path) -> int:
    """Bytes of a bag: the file, or the sum of a ROS 2 bag directory's files."""
    if path.is_dir():
        return sum(f.stat().st_size for f in path.rglob("*") if f.is_file())
    return path.stat().st_size


@dataclass(frozen=True)
class OdomSample:
    ns: int
    v_xy_base: tuple[float, float]
    wz_rad_s: float


@dataclass(frozen=True)
class Event:
    ns: int
    station: str
    kind: str
    detail: str


@dataclass(frozen=True)
class StampedPose:
    ns: int
    pose: tuple[float, float, float]


def stamp(msg: Any) -> int:
    return int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)


def planar(position: Any, orientation: Any) -> tuple[float, float, float]:
    return (float(position.x), float(position.y),
            C.quaternion_yaw(orientation.x, orientation.y, orientation.z, orientation.w))


def scan_from_msg(msg: Any, threshold: float) -> Scan:
    ranges = np.asarray(msg.ranges, np.float32).astype(np.float64)
    n = ranges.shape[0]
    inc, a0 = float(msg.angle_increment), float(msg.angle_min)
    if n and abs(abs(inc) * n - 2.0 * math.pi) < _FULL_TURN_TOL * n:
        inc = math.copysign(2.0 * math.pi / n, inc)
        k = round(a0 / inc)
        if abs(a0 - k * inc) < _FULL_TURN_TOL:
            a0 = k * inc if k else 0.0
    angles = np.asarray(wrap_angle(a0 + np.arange(n) * inc))
    valid = np.isfinite(ranges) & (ranges >= msg.range_min) & (ranges <= msg.range_max)
    ranges[~valid] = np.nan
    inten = np.asarray(msg.intensities, np.float32).astype(np.float64)
    if inten.shape[0] != n:  # a scan without intensities cannot flag reflectors
        inten = np.full(n, np.nan)
    inten[~valid] = np.nan
    flag = valid & (inten >= threshold)
    return Scan(scanner=str(msg.header.frame_id).lstrip("/"), t_s=stamp(msg) * 1e-9,
                angles_rad=angles,
                ranges_m=ranges, intensity=inten, flag=flag, self_hit=np.zeros(n, bool),
                pose_world=np.full(3, np.nan))


class Bag:
    """An open bag and what its topics hold."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        if not self.path.exists():
            raise InputError(str(path), "<file>", "an existing bag (ROS 1 .bag or ROS 2 directory)")
        try:
            size = bag_bytes(self.path)
        except OSError as exc:
            raise InputError(str(path), "<file>", f"a readable bag ({exc.strerror})") from None
        if size > MAX_BAG_BYTES:
            raise InputError(str(path), "<file>", f"a bag of at most {MAX_BAG_BYTES} bytes "
                             f"(this one has {size})")
        try:
            self.reader = AnyReader([self.path])
            self.reader.open()
        except Exception as exc:  # rosbags raises several kinds for unreadable bags
            why = " ".join(str(exc).split())[:160]
            raise InputError(str(path), "<file>", f"a readable ROS bag ({why})") from None
        self.types = {c.topic: c.msgtype for c in self.reader.connections}

    def close(self) -> None:
        self.reader.close()

    @property
    def span_ns(self) -> tuple[int, int]:
        """The first and the last message's log time (ns); (0, 0) for an empty bag."""
        try:
            return int(self.reader.start_time), int(self.reader.end_time)
        except Exception:  # rosbags raises on an empty bag
            return 0, 0

    def __enter__(self) -> Bag:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def custom(self) -> str | None:
        """A twin recording's settings (metadata ``custom_data["twin"]``), if any."""
        for r in self.reader.readers:  # rosbag2: the directory's metadata.yaml
            meta = getattr(getattr(r, "storage", None), "metadata", None)
            custom = getattr(meta, "custom", None) if meta is not None else None
            if isinstance(custom, dict) and isinstance(custom.get(C.CUSTOM_KEY), str):
                return str(custom[C.CUSTOM_KEY])
        return None

    def topics_of(self, msgtype: str) -> list[str]:
        return sorted(t for t, m in self.types.items() if m == msgtype)

    def messages(self, topics: Sequence[str]) -> Iterator[tuple[str, int, Any]]:
        """(topic, bag time [ns], message) of ``topics`` in bag-time order."""
        conns = [c for c in self.reader.connections if c.topic in set(topics)]
        if not conns:
            return
        it = self.reader.messages(connections=conns)
        while True:
            try:
                c, ns, raw = next(it)
            except StopIteration:
                return
            except Exception as exc:  # a corrupt chunk or index: rosbags raises several kinds
                why = " ".join(str(exc).split())[:120]
                raise InputError(str(self.path), "<file>", f"a readable ROS bag "
                                 f"({type(exc).__name__}: {why})") from None
            if len(raw) > MAX_MESSAGE_BYTES:
                raise InputError(str(self.path), c.topic, f"messages of at most "
                                 f"{MAX_MESSAGE_BYTES} bytes (one at {ns} ns has {len(raw)})")
            try:
                msg = self.reader.deserialize(raw, c.msgtype)
            except Exception as exc:  # rosbags raises several kinds on a corrupt message
                raise InputError(str(self.path), c.topic, f"messages that decode as "
                                 f"{c.msgtype} (one at {ns} ns: {type(exc).__name__})"
                                 ) from None
            yield c.topic, int(ns), msg

    def static_mounts(self, base_frame: str = C.FRAME_BASE) -> dict[str, ScannerExtrinsics]:
        """Child frames of ``base_frame`` on ``/tf_static`` as planar mounts."""
        out: dict[str, ScannerExtrinsics] = {}
        for _, _, msg in self.messages([t for t in (C.TOPIC_TF_STATIC,) if t in self.types]):
            for tf in msg.transforms:
                if tf.header.frame_id.lstrip("/") == base_frame:
                    name = tf.child_frame_id.lstrip("/")
                    out[name] = ScannerExtrinsics(
                        name, planar(tf.transform.translation, tf.transform.rotation))
        return out

    def events(self) -> list[Event]:
        out: list[Event] = []
        if self.types.get(C.TOPIC_EVENTS) != "std_msgs/msg/String":
            return out
        for _, ns, msg in self.messages([C.TOPIC_EVENTS]):
            if (e := parse_event(ns, msg)) is not None:
                out.append(e)
        return out


def parse_event(ns: int, msg: Any) -> Event | None:
    """A twin station event (JSON in std_msgs/String), None for anything else."""
    try:
        d = json.loads(msg.data)
        return Event(ns, str(d["station"]), str(d["kind"]), str(d["detail"]))
    except (ValueError, KeyError, TypeError, AttributeError):
        return None
