"""Parallel rollouts: the grasping world replicated in worker processes or Ray actors.

:class:`ParallelGraspAgent` is a :class:`~envs.agent.GraspAgent` (its own world serves the
noise-free rollouts of evaluations) whose :meth:`~ParallelGraspAgent.sample_batch` splits a
batch of rollout requests into one block per worker (every ``workers``-th request), block
``i`` always to worker ``i``. Every worker builds the same world from the same configs, every
request carries its own seed, and a world's episode does not depend on the episodes before it
(:class:`~envs.world.GraspWorld`), so the samples are those of a serial agent whatever the
number of workers (tested).

Two pools: ``local`` (spawned processes of this machine) and ``ray`` (one Ray actor per
worker, on whatever cluster ``ray.init`` joined — the sweep's ``--backend ray``).
"""

from __future__ import annotations

import multiprocessing
import traceback
from collections.abc import Sequence
from typing import Any, NamedTuple

import numpy as np

from envs.agent import GraspAgent
from envs.config import ConditionConfig, PlacementConfig, WorldConfig
from envs.world import GraspWorld
from gps.agent import Policy
from gps.sample import Sample
from gps.utils.cluster import init_ray

__all__ = ["POOLS", "ParallelGraspAgent"]

POOLS = ("local", "ray")
"""Worker pools of :class:`ParallelGraspAgent`."""

def _make_agent(world: WorldConfig, conditions: Sequence[ConditionConfig], images: bool,
                placement: PlacementConfig | None, observe_posture: bool) -> GraspAgent:
    import torch
    from threadpoolctl import threadpool_limits

    from gps.utils.numerics import flush_denormals

    flush_denormals()
    torch.set_num_threads(1)  # one worker per core: threads would only contend
    threadpool_limits(1)
    return GraspAgent(GraspWorld(world, list(conditions)), images, placement, observe_posture)


class _Replica:
    """One replica of the world: what a worker process or a Ray actor holds and runs."""

    def __init__(self, *args: Any):
        self.agent = _make_agent(*args)

    def run(self, block: list[tuple[Policy, int, int]],
            noisy: bool) -> tuple[list[_Packed], float]:
        """The samples of ``(policy, condition, seed)`` requests, and the time spent rendering."""
        before = self.agent.render_seconds
        samples = [self.agent.sample(policy, m, np.random.default_rng(seed), noisy)
                   for policy, m, seed in block]
        return [_pack(s, self.agent) for s in samples], self.agent.render_seconds - before

    def evaluate(self, trials: list[Any]) -> list[_Packed]:
        """:meth:`GraspAgent.evaluate` of the trials."""
        return [_pack(s, self.agent) for s in self.agent.evaluate(trials)]


class _Packed(NamedTuple):
    """A sample on its way back from a worker, its camera pixels as bytes again."""

    X: np.ndarray
    U: np.ndarray
    pixels: np.ndarray | None
    state: np.ndarray
    success: bool
    extras: dict[str, np.ndarray]


def _pack(sample: Sample, agent: GraspAgent) -> _Packed:
    """The sample with the image part of its observations as uint8 (a quarter of the bytes).

    The observations hold ``pixel / 255`` in float32, so the pixel is ``round(o · 255)``
    exactly and :func:`_unpack` gives back the same floats.
    """
    if not agent.images:
        return _Packed(sample.X, sample.U, None, sample.obs, sample.success,
                       dict(sample.extras))
    n = agent.dO - agent.state_dim
    pixels = np.rint(sample.obs[:, :n] * 255.0).astype(np.uint8)
    return _Packed(sample.X, sample.U, pixels, sample.obs[:, n:], sample.success,
                   dict(sample.extras))


def _unpack(packed: _Packed) -> Sample:
    obs = packed.state if packed.pixels is None else np.concatenate(
        [packed.pixels.astype(np.float32) / 255.0, packed.state], axis=1)
    return Sample(packed.X, packed.U, obs, packed.success, packed.extras)


def _serve(connection: Any, args: tuple[Any, ...]) -> None:
    """A worker process: build the replica, then answer ``(method, arguments)`` messages."""
    try:
        replica = _Replica(*args)
        connection.send(("ready", None))
        while (message := connection.recv()) is not None:
            method, arguments = message
            connection.send(("result", getattr(replica, method)(*arguments)))
    except EOFError:  # the parent went away
        pass
    except Exception:  # noqa: BLE001 - the parent re-raises it with the traceback
        connection.send(("error", traceback.format_exc()))


class ParallelGraspAgent(GraspAgent):
    """A grasp agent whose batches of rollouts run in ``workers`` replicas of its world.

    Args:
        world: The agent's own world (evaluations, single rollouts); the workers rebuild it
            from ``world.config`` and its conditions as built.
        images: Render camera observations.
        placement: See :class:`~envs.agent.GraspAgent`.
        observe_posture: See :class:`~envs.agent.GraspAgent`.
        workers: Number of worker replicas.
        pool: ``local`` (spawned processes) or ``ray`` (actors; ``ray.init`` first, or a
            local Ray is started).
    """

    def __init__(self, world: GraspWorld, images: bool = False,
                 placement: PlacementConfig | None = None, observe_posture: bool = True,
                 workers: int = 2, pool: str = "local"):
        super().__init__(world, images, placement, observe_posture)
        if workers < 1:
            raise ValueError(f"workers must be >= 1, got {workers}")
        if pool not in POOLS:
            raise ValueError(f"unknown worker pool {pool!r}; expected one of {POOLS}")
        self.workers, self.pool_name = workers, pool
        self._args = (world.config, tuple(self.nominal_conditions), images, placement,
                      observe_posture)
        self._workers: list[tuple[Any, Any]] = []
        """The local pool's (process, pipe) per worker."""
        self._actors: list[Any] = []

    def sample_batch(self, requests: list[tuple[Policy, int]], seeds: list[int],
                     noisy: bool = True) -> list[Sample]:
        """Roll the requests out in the workers; the samples of a serial agent, in order."""
        items = [(policy, m, int(seed)) for (policy, m), seed in zip(requests, seeds,
                                                                     strict=True)]
        results = self._map("run", [(block, noisy) for block in self._blocks(items)])
        # the workers render side by side: their summed time over the worker count is the
        # share of this batch's wall time that went to rendering
        self.render_seconds += sum(r[1] for r in results) / max(1, len(results))
        return [_unpack(s) for s in self._interleaved([r[0] for r in results])]

    def evaluate(self, trials: list[tuple[Policy, int, tuple[float, float],
                                          tuple[float, float, float]]]) -> list[Sample]:
        """:meth:`GraspAgent.evaluate` in the workers: the samples of a serial agent."""
        results = self._map("evaluate", [(block,) for block in self._blocks(trials)])
        return [_unpack(sample) for sample in self._interleaved(results)]

    def _blocks(self, items: list[Any]) -> list[list[Any]]:
        """One block per worker: every ``workers``-th item.

        A batch ordered by condition then gives every block the same mix of conditions (and
        of their costs). An empty list still makes one block, so an empty batch starts the
        workers (and a caller can start them untimed).
        """
        return [items[k::self.workers] for k in range(min(self.workers, len(items)))] or [[]]

    def _interleaved(self, blocks: list[list[Any]]) -> list[Any]:
        """The blocks' results back in the order of the items (the inverse of :meth:`_blocks`)."""
        return [blocks[i % len(blocks)][i // len(blocks)]
                for i in range(sum(len(block) for block in blocks))]

    def _map(self, method: str, arguments: list[tuple[Any, ...]]) -> list[Any]:
        """Replica ``method`` (``run`` or ``evaluate``) of argument tuple i on worker i, in order.

        Worker ``i`` always gets block ``i``, so every replica sees the same sequence of
        rollouts in every run (a second guard of repeatability, beside the world's own).

        Raises:
            RuntimeError: A worker failed (its traceback is in the message) or died.
        """
        if self.pool_name == "ray":
            ray = init_ray(self.workers)
            if not self._actors:
                actor = ray.remote(num_cpus=1)(_Replica)
                self._actors = [actor.remote(*self._args) for _ in range(self.workers)]
            return ray.get([getattr(a, method).remote(*args)
                            for a, args in zip(self._actors, arguments, strict=False)])
        if not self._workers:
            ctx = multiprocessing.get_context("spawn")
            for _ in range(self.workers):
                parent, child = ctx.Pipe()
                process = ctx.Process(target=_serve, args=(child, self._args), daemon=True)
                process.start()
                self._workers.append((process, parent))
            for k in range(self.workers):
                self._receive(k)
        for (_, connection), args in zip(self._workers, arguments, strict=False):
            connection.send((method, args))
        return [self._receive(k) for k in range(len(arguments))]

    def _receive(self, k: int) -> Any:
        """The next answer of worker ``k``."""
        try:
            kind, payload = self._workers[k][1].recv()
        except EOFError:
            self.close()
            raise RuntimeError(f"rollout worker {k} died (killed, or out of memory?)") from None
        if kind == "error":
            self.close()
            raise RuntimeError(f"rollout worker {k} failed:\n{payload}")
        return payload

    def close(self) -> None:
        """Stop the workers (the agent's own world stays open)."""
        for process, connection in self._workers:
            try:
                connection.send(None)
            except (BrokenPipeError, OSError):
                pass
            process.join(timeout=5)
            if process.is_alive():
                process.terminate()
        self._workers = []
        if self._actors:
            import ray

            for actor in self._actors:
                ray.kill(actor)
            self._actors = []
