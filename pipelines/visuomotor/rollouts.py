"""The stage-1 rollouts of a run, kept in its directory as ``stage1_rollouts.npz``.

Stage 1's rollouts are what GPS's stage 2 starts from (the local controllers and the
dynamics fitted to them). A model-free method given the same head start, such as RLPD
(Ball et al., ICML 2023) with prior data, needs them as transitions; this file holds them
raw, on the privileged state, one row per rollout:

- ``X`` (N, T, dX) states and ``U`` (N, T, dU) the torques applied (clipped to the limits);
- ``final_state`` (N, dX) the state after the last action;
- ``target_points`` (N, 9) the true grasp posture the state is relative to;
- ``success`` (N,) the grasp outcome, ``condition`` (N,) and ``iteration`` (N,).

The file is rewritten atomically after each stage-1 iteration, before its checkpoint; rows
of an iteration a resumed run repeats are replaced, so no rollout is counted twice.
"""

from __future__ import annotations

import io
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from gps.sample import SampleList
from gps.utils.io import atomic_write_bytes

__all__ = ["ROLLOUTS_FILE", "append_rollouts", "load_rollouts"]

ROLLOUTS_FILE = "stage1_rollouts.npz"
"""Name of the stage-1 rollouts in a run directory."""

_FIELDS = ("X", "U", "final_state", "target_points", "success", "condition", "iteration")


def append_rollouts(path: Path, samples: Sequence[SampleList], iteration: int) -> None:
    """Add one iteration's samples (a list per condition) to the file at ``path``.

    Rows of ``iteration`` or later already in the file (left by a killed run that resumes
    from an earlier checkpoint) are dropped first.

    Raises:
        ValueError: A sample lacks the ``final_state`` or ``target_points`` extras (its agent
            is not the grasp agent).
    """
    rows: dict[str, list[np.ndarray]] = {k: [] for k in _FIELDS}
    for m, sample_list in enumerate(samples):
        for sample in sample_list:
            missing = {"final_state", "target_points"} - set(sample.extras)
            if missing:
                raise ValueError(f"samples lack {sorted(missing)}: only the grasp agent's "
                                 "rollouts can be saved as stage-1 rollouts")
            for key, value in (("X", sample.X), ("U", sample.U),
                               ("final_state", sample.extras["final_state"]),
                               ("target_points", sample.extras["target_points"]),
                               ("success", np.bool_(sample.success)),
                               ("condition", np.int64(m)), ("iteration", np.int64(iteration))):
                rows[key].append(np.asarray(value))
    new: dict[str, Any] = {k: np.stack(v) for k, v in rows.items()}
    if path.is_file():
        old = load_rollouts(path)
        keep = old["iteration"] < iteration
        new = {k: np.concatenate([old[k][keep], new[k]]) for k in _FIELDS}
    buffer = io.BytesIO()
    np.savez_compressed(buffer, **new)
    atomic_write_bytes(path, buffer.getvalue())


def load_rollouts(path: Path) -> dict[str, np.ndarray]:
    """The arrays of a stage-1 rollouts file (see the module docstring).

    Raises:
        ValueError: The file lacks one of the fields.
    """
    with np.load(path, allow_pickle=False) as data:
        missing = [k for k in _FIELDS if k not in data.files]
        if missing:
            raise ValueError(f"{path} is not a stage-1 rollouts file (no {', '.join(missing)})")
        return {k: data[k] for k in _FIELDS}
