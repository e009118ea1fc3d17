"""The run directory of ``gps train``: what a start, a restart and a resume may find there.

A run directory is written only after the config has been validated, so a start that failed
before its first checkpoint leaves at most a ``config.yaml``, and starting again overwrites
it. ``--resume`` needs a checkpoint, and the config must match the one saved, except for
settings that change how the run is executed, not what it computes (:data:`EXECUTION_KEYS`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

from gps.utils.config import ConfigError, from_dict, to_dict
from gps.utils.io import atomic_write_text

__all__ = ["EXECUTION_KEYS", "RunDirError", "config_differences", "prepare_run_dir"]

EXECUTION_KEYS = ("sampling_workers", "sampling_pool", "torch_threads", "tensorboard")
"""Config keys a resumed run may change: the samples do not depend on the worker count or
pool (each rollout has its own seed); torch's thread count changes only the summation order
of its kernels, so later iterations may differ in their last bits; where the TensorBoard log
goes changes nothing the run computes."""


class RunDirError(ConfigError):
    """The run directory cannot be used as asked (the message says why and what to do)."""


def config_differences(saved: dict[str, Any], current: dict[str, Any],
                       prefix: str = "") -> list[str]:
    """Dotted keys whose values differ between two plain config trees."""
    keys: list[str] = []
    for key in sorted(set(saved) | set(current)):
        path = f"{prefix}.{key}" if prefix else key
        a, b = saved.get(key), current.get(key)
        if isinstance(a, dict) and isinstance(b, dict):
            keys += config_differences(a, b, path)
        elif a != b:
            keys.append(path)
    return keys


def prepare_run_dir(out: Path, config: Any, resume: bool) -> bool:
    """Check ``out`` for a start (or a resume) of ``config``; clean up; write ``config.yaml``.

    A resume keeps the saved ``config.yaml`` (the run's own); a start writes it.

    Returns:
        True if the run resumes from ``out/checkpoint.pt``.

    Raises:
        RunDirError: ``out`` is a file; it holds a run (a checkpoint) and ``resume`` is False;
            ``resume`` with no checkpoint; or ``resume`` with a config that differs in a key
            that changes the result (the message lists the keys).
    """
    if out.exists() and not out.is_dir():
        raise RunDirError(f"--out {out} is a file, not a run directory")
    checkpoint = out / "checkpoint.pt"
    saved_path = out / "config.yaml"
    current = to_dict(config)
    if resume:
        if not checkpoint.is_file():
            raise RunDirError(f"--resume: {out} holds no checkpoint to resume; start the run "
                              "without --resume")
        saved = yaml.safe_load(saved_path.read_text()) if saved_path.is_file() else {}
        differ = [k for k in config_differences(_with_defaults(saved or {}, config), current)
                  if k not in EXECUTION_KEYS]
        if differ:
            raise RunDirError(f"--resume: the config differs from {saved_path} in "
                              f"{', '.join(differ)}; resume with the saved config or start "
                              "another --out")
        _remove_stray_temporaries(out)
        return True
    if checkpoint.is_file():
        raise RunDirError(f"{out} already holds a run; pass --resume to continue it or "
                          "choose another --out")
    _remove_stray_temporaries(out)
    atomic_write_text(saved_path, yaml.safe_dump(current, sort_keys=False))
    return False


def _with_defaults(saved: dict[str, Any], config: Any) -> dict[str, Any]:
    """The saved config with the defaults of keys it lacks (added to the code since).

    A run saved before a setting existed ran with that setting's default, so a resume with
    the default is the same run. A saved config that no longer builds (a key removed since)
    is compared as it is, and the comparison names the key.
    """
    try:
        return to_dict(from_dict(type(config), saved))
    except (ConfigError, TypeError, ValueError):
        return saved


def _remove_stray_temporaries(out: Path) -> None:
    """Delete the temporary files of atomic writes a killed run left behind."""
    if out.is_dir():
        for tmp in out.glob(".*.tmp"):
            tmp.unlink(missing_ok=True)
