"""Starting and joining Ray clusters without exposing this machine.

A local cluster is started with Ray's token authentication on (``RAY_AUTH_MODE=token``,
the token in ``~/.ray/auth_token``, readable by this user only) and its node address on
the loopback interface. Recent Ray versions open their gRPC ports on every interface
whatever the node address, so the token is what keeps other machines out: a process
without it cannot join or call the cluster. Joining a real cluster takes its address
explicitly; see the README's "Scaling past one machine" for running one safely (a private
network or an SSH tunnel to the head, and the head's token copied to each client).
"""

from __future__ import annotations

import os
from typing import Any

from gps.utils.errors import InputError

__all__ = ["CORES_VARIABLE", "init_ray", "usable_cores"]

CORES_VARIABLE = "GPS_GRASP_CORES"
"""Environment variable that caps :func:`usable_cores` (a job backend sets it for the jobs it
runs side by side)."""


def usable_cores() -> int:
    """CPU cores this process may run on: its affinity mask, capped by ``GPS_GRASP_CORES``.

    Raises:
        InputError: ``GPS_GRASP_CORES`` is set but not a positive integer.
    """
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (
        os.cpu_count() or 1)
    cap = os.environ.get(CORES_VARIABLE)
    if cap is not None:
        if not cap.isdigit() or int(cap) < 1:
            raise InputError(f"{CORES_VARIABLE} must be a positive integer, got {cap!r}")
        cores = min(cores, int(cap))
    return max(1, cores)


def init_ray(num_cpus: int, address: str | None = None) -> Any:
    """``ray.init`` a local, token-protected cluster of ``num_cpus`` CPUs, or join ``address``.

    Does nothing if Ray is already initialised. Returns the ``ray`` module.

    Raises:
        RuntimeError: Ray is not installed (``pip install -e '.[ray]'``).
    """
    try:
        import ray
    except ImportError as err:
        raise RuntimeError("the ray backend needs Ray: pip install -e '.[ray]'") from err
    if not ray.is_initialized():
        if address is None:
            os.environ.setdefault("RAY_AUTH_MODE", "token")
            ray.init(num_cpus=num_cpus, include_dashboard=False, log_to_driver=False,
                     configure_logging=False, _node_ip_address="127.0.0.1")
        else:
            ray.init(address=address, log_to_driver=False)
    return ray
