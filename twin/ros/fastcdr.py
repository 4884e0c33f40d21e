"""CDR serialization of fixed-layout messages by patching numbers into a template.

The recorder writes four messages per control tick (odometry, IMU, /tf, truth). Building a
``rosbags`` message object and serializing it costs ~30 us per message, about as much as a
whole control tick of the mission at the reduced setting. A message whose strings and array
sizes do not change (every per-tick message here) has a fixed byte layout: it is serialized
once by rosbags with a distinct sentinel in every number that changes, the sentinels are
located in the bytes, and each later message is the template with its numbers packed at those
offsets (``struct.pack_into``). The bytes are exactly those rosbags would write
(``tests/test_ros_bag.py`` decodes them with another library).
"""

from __future__ import annotations

import struct
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from twin.ros.messages import TYPESTORE


def _sentinel_float(k: int) -> float:
    return float(struct.unpack("<d", bytes([0xA5, k, 0x5A, 0xC3, 0x3C, 0x96, 0x69, 0x7E]))[0])


def _sentinel_int(k: int) -> int:
    return int(struct.unpack("<i", bytes([k, 0x77, 0x3A, 0x5C]))[0])


class CdrTemplate:
    """``make(floats, ints)`` builds the message; ``n_float`` float64 and ``n_int`` 32-bit
    integer fields (stamps) are patched per message."""

    def __init__(self, msgtype: str, make: Callable[[list[float], list[int]], Any],
                 n_float: int, n_int: int) -> None:
        fs = [_sentinel_float(k) for k in range(n_float)]
        ints = [_sentinel_int(k) for k in range(n_int)]
        raw = bytes(TYPESTORE.serialize_cdr(make(fs, ints), msgtype))
        self.raw = raw
        self.f_off = [self._find(raw, struct.pack("<d", f)) for f in fs]
        self.i_off = [self._find(raw, struct.pack("<i", i)) for i in ints]
        self.f_fmt = struct.Struct("<d")
        self.i_fmt = struct.Struct("<I")

    @staticmethod
    def _find(raw: bytes, pattern: bytes) -> int:
        at = raw.find(pattern)
        if at < 0 or raw.find(pattern, at + 1) >= 0:
            raise ValueError("template field not found exactly once")
        return at

    def serialize(self, floats: Sequence[float], ints: Sequence[int]) -> bytes:
        return bytes(self.patch(floats, ints))

    def patch(self, floats: Sequence[float], ints: Sequence[int]) -> bytearray:
        b = bytearray(self.raw)
        pf, pi = self.f_fmt.pack_into, self.i_fmt.pack_into
        for off, v in zip(self.f_off, floats, strict=True):
            pf(b, off, v)
        for off, i in zip(self.i_off, ints, strict=True):
            pi(b, off, i)
        return b


def float32_array_offset(raw: bytes, first: np.float32, n: int) -> int:
    """Offset of an n-element float32 sequence whose first element is the sentinel ``first``
    (the element count, a uint32, precedes it)."""
    at = CdrTemplate._find(raw, np.float32(first).tobytes())
    if struct.unpack_from("<I", raw, at - 4)[0] != n:
        raise ValueError("array length not found before the array")
    return at
