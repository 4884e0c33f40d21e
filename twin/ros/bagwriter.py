"""``BagWriter``: one rosbag2 directory (MCAP storage, optionally zstd chunks) written topic by
topic: one connection per topic (latched topics re-delivered to late joiners), stamps in
simulation seconds offset by ``epoch_ns``, a message count, the twin's settings as custom
metadata on close."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability
from rosbags.interfaces import QosTime as QT
from rosbags.rosbag2 import CompressionFormat, CompressionMode, StoragePlugin, Writer

from twin.ros import conventions as C
from twin.ros import messages as M

# latched like a static transform publisher, so `ros2 bag play` re-delivers it to late joiners
_LATCHED = Qos(QosHistory.KEEP_LAST, 1, QosReliability.RELIABLE, QosDurability.TRANSIENT_LOCAL,
               QT(0, 0), QT(0, 0), QosLiveliness.AUTOMATIC, QT(0, 0), False)


class BagWriter:
    def __init__(self, path: str | Path, epoch_ns: int = 0, compress: bool = True) -> None:
        self.path = Path(path)
        self.epoch_ns = epoch_ns
        self.compress = compress
        self.writer: Writer | None = None
        self.conn: dict[str, Any] = {}
        self.n_messages = 0

    @property
    def is_open(self) -> bool:
        return self.writer is not None

    def open(self, topics: Sequence[tuple[str, str, bool]]) -> None:
        """Create the bag with ``(topic, msgtype, latched)`` connections."""
        self.writer = Writer(self.path, version=9, storage_plugin=StoragePlugin.MCAP)
        if self.compress:
            self.writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
        self.writer.open()
        for topic, msgtype, latched in topics:
            self.conn[topic] = self.writer.add_connection(
                topic, msgtype, typestore=M.TYPESTORE,
                offered_qos_profiles=[_LATCHED] if latched else [])

    def ns(self, t_s: float) -> int:
        """The bag stamp of simulation time ``t_s``."""
        return self.epoch_ns + C.stamp_ns(t_s)

    def write(self, topic: str, ns: int, msg: Any) -> None:
        c = self.conn[topic]
        self.write_raw(topic, ns, M.TYPESTORE.serialize_cdr(msg, c.msgtype))

    def write_raw(self, topic: str, ns: int, data: bytes | memoryview) -> None:
        assert self.writer is not None
        self.writer.write(self.conn[topic], ns, data)
        self.n_messages += 1

    def close(self, custom_yaml: str) -> None:
        """Close the bag with ``custom_yaml`` in its metadata (``custom_data[C.CUSTOM_KEY]``)."""
        if self.writer is None:
            return
        self.writer.set_custom_data(C.CUSTOM_KEY, custom_yaml)
        self.writer.close()
        self.writer = None
