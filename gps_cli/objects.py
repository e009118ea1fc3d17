"""Object arguments of the commands: names, files, folders and list files, checked up front."""

from __future__ import annotations

from collections.abc import Sequence

from gps.utils.errors import InputError

__all__ = ["object_list"]


def object_list(items: Sequence[str], option: str) -> list[str]:
    """``items`` expanded by :func:`envs.objects.expand_objects`.

    Raises:
        InputError: An item is not an object, a file, a folder or a list of them; the
            message names ``option`` and the item.
    """
    from envs.objects import expand_objects

    try:
        return expand_objects(items)
    except (ValueError, FileNotFoundError) as err:
        raise InputError(f"{option}: {err}") from None
