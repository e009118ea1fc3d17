"""Run configs (YAML). ``config_path(name)`` resolves a shipped config by name."""

from __future__ import annotations

from pathlib import Path

__all__ = ["config_path"]


def config_path(name: str) -> Path:
    """Path of a config: an existing file as given, else ``configs/<name>.yaml`` shipped here.

    Raises:
        FileNotFoundError: Neither exists; the message lists the shipped configs.
    """
    given = Path(name)
    if given.is_file():
        return given
    shipped = Path(__file__).with_name(f"{name}.yaml")
    if shipped.is_file():
        return shipped
    names = sorted(p.stem for p in Path(__file__).parent.glob("*.yaml"))
    raise FileNotFoundError(f"config {name!r} is neither a file nor a shipped config; "
                            f"shipped: {names}")
