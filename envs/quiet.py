"""Silence PyBullet's C-level console output (build banner, URDF importer warnings)."""

from __future__ import annotations

import contextlib
import os
import sys
from collections.abc import Iterator

__all__ = ["quiet_stdout"]


@contextlib.contextmanager
def quiet_stdout() -> Iterator[None]:
    """Redirect file descriptor 1 to ``/dev/null`` inside the block (Python's and C's prints).

    Set ``GPS_GRASP_VERBOSE=1`` to keep PyBullet's messages.
    """
    if os.environ.get("GPS_GRASP_VERBOSE"):
        yield
        return
    sys.stdout.flush()
    try:
        saved = os.dup(1)
    except OSError:  # no real stdout (some embedded interpreters): nothing to silence
        yield
        return
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 1)
        yield
    finally:
        sys.stdout.flush()
        os.dup2(saved, 1)
        os.close(saved)
        os.close(devnull)
