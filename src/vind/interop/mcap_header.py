"""What kind of MCAP file a path is, from its first bytes: the magic and the Header record's
profile (``ros1``, ``ros2``, or a Vind recording's). A module of its own so that the ROS bag
reader and Vind's MCAP reader, which use each other's conversions, can both ask."""

from __future__ import annotations

from pathlib import Path

__all__ = ["MCAP_MAGIC", "mcap_profile"]

MCAP_MAGIC = b"\x89MCAP0\r\n"


def mcap_profile(path: Path) -> bytes | None:
    """The profile of an MCAP file's Header record (``b"ros2"``, ``b""``, ...), None if the
    path is not a readable MCAP file."""
    if not path.is_file():
        return None
    try:
        with path.open("rb") as f:
            head = f.read(4096)
    except OSError:
        return None
    if not head.startswith(MCAP_MAGIC):
        return None
    at = len(MCAP_MAGIC)
    # the Header record: opcode 0x01, u64 length, then profile as u32 length + bytes
    if len(head) < at + 13 or head[at] != 0x01:
        return None
    n = int.from_bytes(head[at + 9 : at + 13], "little")
    return head[at + 13 : at + 13 + n]
