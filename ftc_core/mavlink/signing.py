"""MAVLink 2 signing keys as files (the signing itself is the codec's, see codec.py)."""

from __future__ import annotations


def read_key(path: str) -> bytes:
    """A signing key file: 64 hex digits, or exactly 32 raw bytes."""
    with open(path, "rb") as fh:
        raw = fh.read().strip()
    try:
        key = bytes.fromhex(raw.decode("ascii")) if len(raw) == 64 else raw
    except (UnicodeDecodeError, ValueError) as exc:
        raise ValueError(f"{path}: not a signing key (64 hex digits or 32 bytes)") from exc
    if len(key) != 32:
        raise ValueError(f"{path}: a signing key is 32 bytes, got {len(key)}")
    return key
