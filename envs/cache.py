"""Where generated assets (convex decompositions, simplified robot meshes) are cached on disk."""

from __future__ import annotations

import os
from pathlib import Path

__all__ = ["cache_dir"]


def cache_dir(sub: str = "") -> Path:
    """Return (and create) the cache folder, ``$GPS_GRASP_CACHE`` or ``~/.cache/gps-grasp``.

    Args:
        sub: Optional sub-folder name, e.g. ``"coacd"``.
    """
    root = Path(os.environ.get("GPS_GRASP_CACHE", Path.home() / ".cache" / "gps-grasp"))
    path = root / sub if sub else root
    path.mkdir(parents=True, exist_ok=True)
    return path
