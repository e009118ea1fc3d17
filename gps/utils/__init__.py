"""Small utilities shared by every package: atomic file writes and typed YAML configs."""

from gps.utils.io import atomic_write_bytes, atomic_write_text

__all__ = ["atomic_write_bytes", "atomic_write_text"]
