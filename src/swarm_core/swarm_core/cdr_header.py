"""The one parser of a leading ``std_msgs/Header`` in classic little-endian CDR (ROS-free).

Every message the swarm reads on a fast path starts with a Header: PoseArray, LaserScan,
TwistStamped. Its CDR bytes are a 4-byte encapsulation header (``00 01`` = little-endian CDR,
then two option bytes), then the body: ``stamp.sec`` (int32), ``stamp.nanosec`` (uint32),
``frame_id`` as uint32 length (counting the terminating NUL) followed by the characters and the
NUL. The next field starts at the end of the string, aligned to its own size; alignment counts from
the body start (:data:`CDR_ORIGIN`). ``swarm_ros.cdr`` and ``swarm_ros.convert`` read headers with
:func:`read_header`; it is here, not there, so ROS-free readers of recorded CDR can use it too.
"""

from __future__ import annotations

import struct
from typing import NamedTuple

#: Bytes of the encapsulation header before the CDR body.
CDR_ORIGIN = 4

_HEADER = struct.Struct("<iII")  # stamp.sec, stamp.nanosec, frame_id length (incl. the NUL)
_NS_PER_S = 1_000_000_000


class CdrHeader(NamedTuple):
    """A message's leading std_msgs/Header read from its CDR bytes."""

    stamp_ns: int  # header.stamp, integer ns
    frame_id: str  # "" when not asked for
    end: int  # body offset just past frame_id's terminating NUL (unaligned)


def align(offset: int, size: int) -> int:
    """``offset`` rounded up to a multiple of ``size`` (1, 2, 4 or 8): CDR's alignment of a field."""
    return (offset + size - 1) & ~(size - 1)


def read_header(data: bytes | memoryview, frame: bool = True) -> CdrHeader | None:
    """The leading std_msgs/Header of classic little-endian CDR ``data``; None for any other encoding.

    ``frame`` false skips decoding ``frame_id`` (returned as ""). Raises nothing: a buffer too short
    to hold a header also gives None, so the caller falls back to a full deserialiser, which reports it.
    """
    if len(data) < CDR_ORIGIN + _HEADER.size or data[0] != 0 or data[1] != 1:
        return None
    sec, nsec, slen = _HEADER.unpack_from(data, CDR_ORIGIN)
    start = CDR_ORIGIN + _HEADER.size
    frame_id = bytes(data[start:start + max(slen - 1, 0)]).decode("utf-8", "replace") if frame else ""
    return CdrHeader(int(sec) * _NS_PER_S + int(nsec), frame_id, _HEADER.size + slen)
