"""TensorBoard scalars of a training run, as SB3, cleanrl and rl-zoo write theirs.

Every iteration's record (``metrics.jsonl``) becomes scalars at one global step that runs on
through both stages: ``cost/<condition>``, ``success/<condition>``, ``kl/<condition>``,
``eta/<condition>``, ``step_mult/<condition>``, ``policy_success/<condition>`` and the
means over conditions under ``.../mean``, and ``time/<phase>`` (seconds), each under the
stage's prefix (``stage1/``, ``stage2/``). Written with torch's own writer
(``torch.utils.tensorboard``); the ``tensorboard`` package is an optional extra
(``pip install 'gps-grasp[tensorboard]'``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from gps.utils.errors import InputError

__all__ = ["TensorBoardLog", "record_scalars"]

_PER_CONDITION = ("cost", "success", "kl", "eta", "step_mult", "policy_success")


def record_scalars(record: dict[str, Any], names: list[str]) -> dict[str, float]:
    """The scalars of one iteration's record, by tag (see the module docstring)."""
    stage = record["stage"]
    scalars: dict[str, float] = {}
    for key in _PER_CONDITION:
        if key in record:
            values = [float(v) for v in record[key]]
            scalars.update({f"{stage}/{key}/{n}": v for n, v in zip(names, values, strict=True)})
            scalars[f"{stage}/{key}/mean"] = float(np.mean(values))
    scalars.update({f"{stage}/time/{k[:-2]}": float(v) for k, v in record.items()
                    if k.endswith("_s")})
    return scalars


class TensorBoardLog:
    """Event files under ``directory``, one scalar per tag and iteration."""

    def __init__(self, directory: Path):
        """Open (or append to) the event files in ``directory``.

        Raises:
            InputError: The ``tensorboard`` package is not installed.
        """
        try:
            from torch.utils.tensorboard import SummaryWriter
        except ImportError:
            raise InputError("tensorboard logging needs the tensorboard package: "
                             "pip install 'gps-grasp[tensorboard]'") from None
        self.directory = directory
        self._writer = SummaryWriter(log_dir=str(directory))

    def write(self, step: int, record: dict[str, Any], names: list[str]) -> None:
        """Write ``record``'s scalars at global step ``step`` and flush them to disk."""
        for tag, value in record_scalars(record, names).items():
            self._writer.add_scalar(tag, value, step)
        self._writer.flush()

    def close(self) -> None:
        """Flush and close the event file."""
        self._writer.close()
