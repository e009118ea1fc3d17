"""Where jobs run: in this process, in local worker processes, or as Ray tasks.

A job is a picklable top-level function and its keyword arguments; a backend runs a list of
them and returns their results in order. Jobs take their inputs by value (configs, policy
bytes) and return their outputs by value, so no backend needs a shared file system.
"""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass, field
from typing import Any, Protocol

from tqdm import tqdm

from gps.utils.cluster import CORES_VARIABLE, init_ray, usable_cores
from gps.utils.errors import InputError

__all__ = ["BACKENDS", "Backend", "Job", "LocalBackend", "RayBackend", "make_backend"]


@dataclass(frozen=True)
class Job:
    """``fn(**kwargs)``; ``name`` labels it in progress bars and errors."""

    name: str
    fn: Callable[..., Any]
    kwargs: dict[str, Any] = field(default_factory=dict)


class Backend(Protocol):
    """Runs jobs; results come back in the order of ``jobs``."""

    workers: int

    def run(self, jobs: Sequence[Job], desc: str = "jobs",
            on_result: Callable[[Job, Any], None] | None = None) -> list[Any]:
        """Run every job; ``on_result(job, result)`` is called as each one finishes."""
        ...


class JobError(RuntimeError):
    """A job raised; the message names it."""


@dataclass
class LocalBackend:
    """Jobs in ``workers`` spawned processes on this machine (1: in this process, in order).

    Spawned (not forked) workers start clean: PyBullet clients and torch thread pools do not
    survive a fork reliably. Each job process gets its share of the cores
    (``GPS_GRASP_CORES``), so that jobs side by side do not each start a worker per core.
    """

    workers: int = 1

    def run(self, jobs: Sequence[Job], desc: str = "jobs",
            on_result: Callable[[Job, Any], None] | None = None) -> list[Any]:
        """Run the jobs; the first failure stops the rest and raises :class:`JobError`."""
        results: list[Any] = [None] * len(jobs)
        bar = tqdm(total=len(jobs), desc=desc, unit="job", disable=None)
        try:
            if self.workers <= 1 or len(jobs) <= 1:
                for i, job in enumerate(jobs):
                    results[i] = _call(job)
                    _done(job, results[i], on_result, bar)
                return results
            ctx = multiprocessing.get_context("spawn")
            n = min(self.workers, len(jobs))
            with ProcessPoolExecutor(n, mp_context=ctx, initializer=_share_cores,
                                     initargs=(max(1, usable_cores() // n),)) as pool:
                pending = {pool.submit(_call, job): i for i, job in enumerate(jobs)}
                while pending:
                    done, _ = wait(pending, return_when=FIRST_COMPLETED)
                    for future in done:
                        i = pending.pop(future)
                        results[i] = future.result()
                        _done(jobs[i], results[i], on_result, bar)
            return results
        finally:
            bar.close()


def _share_cores(cores: int) -> None:
    """A job process's share of the cores: what its runs' worker counts default to."""
    os.environ[CORES_VARIABLE] = str(cores)


@dataclass
class RayBackend:
    """Jobs as Ray tasks (one CPU each), on a cluster at ``address`` or a local Ray.

    ``address=None`` starts a local Ray with ``workers`` CPUs (the CI test of this backend);
    ``"auto"`` joins the cluster this machine belongs to. Needs ``pip install -e .[ray]``.
    """

    workers: int = 1
    address: str | None = None

    def run(self, jobs: Sequence[Job], desc: str = "jobs",
            on_result: Callable[[Job, Any], None] | None = None) -> list[Any]:
        """Run the jobs as tasks; a failed task raises :class:`JobError` naming its job."""
        ray = init_ray(self.workers, self.address)
        task = ray.remote(num_cpus=1)(_call)
        refs = {task.remote(job): i for i, job in enumerate(jobs)}
        results: list[Any] = [None] * len(jobs)
        bar = tqdm(total=len(jobs), desc=f"{desc} (ray)", unit="job", disable=None)
        try:
            while refs:
                done, _ = ray.wait(list(refs), num_returns=1)
                i = refs.pop(done[0])
                try:
                    results[i] = ray.get(done[0])
                except ray.exceptions.RayTaskError as err:
                    raise JobError(f"job {jobs[i].name} failed: {err}") from err
                _done(jobs[i], results[i], on_result, bar)
        finally:
            bar.close()
        return results


def _call(job: Job) -> Any:
    from gps.utils.numerics import flush_denormals

    flush_denormals()  # a fresh worker process: before its first torch kernel
    try:
        return job.fn(**job.kwargs)
    except InputError as err:  # the user's input: stays an InputError, the CLI's one line
        raise type(err)(f"job {job.name}: {err}") from err
    except Exception as err:
        raise JobError(f"job {job.name} failed: {type(err).__name__}: {err}") from err


def _done(job: Job, result: Any, on_result: Callable[[Job, Any], None] | None,
          bar: tqdm) -> None:
    if on_result is not None:
        on_result(job, result)
    bar.update(1)


BACKENDS = ("local", "ray")
"""Names accepted by :func:`make_backend`."""


def make_backend(name: str, workers: int = 1, address: str | None = None) -> Backend:
    """The backend called ``name`` with ``workers`` parallel jobs.

    Raises:
        ValueError: An unknown backend name or fewer than one worker.
    """
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    if name == "local":
        if address is not None:
            raise ValueError("--address is for the ray backend")
        return LocalBackend(workers)
    if name == "ray":
        return RayBackend(workers, address)
    raise ValueError(f"unknown backend {name!r}; expected one of {BACKENDS}")
