"""``gps bench train``: one MDGPS iteration of a real run config phase by phase, and whole runs.

The iteration timed is MDGPS iteration 1 from the config's initial controllers (iteration 0
trains the policy twice, once to make its first linearisation meaningful, so it is not the
steady state); it runs once per sampling-worker count from the same algorithm state, so
every count does the same work. Beside it, the S-step's throughput (images/s over the whole
update, data preparation included) is compared with the bare forward + backward + Adam step
of the same network on one fixed batch, in the same process: the ratio says whether the data
pipeline starves the network.

With ``whole_run``, the config is then trained twice from start to end: from an empty cache
(the regressor's data set and training included) and again with that cache warm, each run's
phases read from its ``timings.json``.
"""

from __future__ import annotations

import copy
import dataclasses
import json
import os
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch
from threadpoolctl import threadpool_limits

from gps.utils.timing import throughput

__all__ = ["run_train", "run_whole"]

EVALUATION_TRIALS = 6
"""Noise-free trials per condition of the timed evaluation."""

PHASES = ("sampling", "rendering", "dynamics", "policy_linearization", "traj_opt",
          "policy_training")


def _bare_images_per_s(network: torch.nn.Module, inputs: torch.Tensor, batch: int,
                       steps: int = 60) -> float:
    """Forward + backward + Adam on one fixed batch: the network's own speed."""
    net = copy.deepcopy(network).train()
    optimizer = torch.optim.Adam(net.parameters(), lr=1e-3)
    x = inputs[:batch].clone()
    prec = torch.eye(7).expand(batch, 7, 7)
    target = torch.zeros(batch, 7)

    def step() -> None:
        diff = net(x) - target
        loss = torch.einsum("bi,bij,bj->", diff, prec, diff) / (2 * batch)
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()

    return throughput(step, steps, batch, warmup=5)


def _denormal_figures(network: torch.nn.Module, inputs: torch.Tensor,
                      batch: int) -> dict[str, float]:
    """The network's training step on real camera frames, denormals kept vs flushed.

    On one thread, where the mode of the calling thread is the mode of every kernel (with
    more, the intra-op pool keeps the mode it was created with), so both figures come from
    this run.
    """
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        torch.set_flush_denormal(False)
        kept = _bare_images_per_s(network, inputs, batch, steps=30)
        torch.set_flush_denormal(True)
        flushed = _bare_images_per_s(network, inputs, batch, steps=30)
    finally:
        torch.set_num_threads(threads)
        torch.set_flush_denormal(True)
    return {"real_frames_1thread_images_per_s_denormals_kept": round(kept, 1),
            "real_frames_1thread_images_per_s_denormals_flushed": round(flushed, 1),
            "denormal_flush_speedup": round(flushed / kept, 3)}


def run_train(config_name: str = "sphere_cylinder_cube", workers: tuple[int, ...] = (1, 2),
              overrides: tuple[str, ...] = ()) -> dict[str, Any]:
    """Time MDGPS iteration 1 of ``config_name`` with each sampling-worker count.

    After each count's iteration, the CNN's evaluation (:data:`EVALUATION_TRIALS` per
    condition) is timed with the same agent.

    Returns:
        ``phases_s`` and ``phase_share`` (the first worker count), ``iteration_s``,
        ``sampling_s`` and ``evaluation_s`` per worker count and ``parallel_speedup``
        (iteration, sampling with rendering, evaluation; last count vs first),
        ``s_step_images_per_s``, ``bare_images_per_s`` and their ratio.
    """
    from envs.parallel import ParallelGraspAgent
    from envs.world import GraspWorld
    from pipelines.visuomotor.config import load_run_config
    from pipelines.visuomotor.evaluate import evaluate_policy
    from pipelines.visuomotor.train import make_agents, make_stage_algorithm, setup_training

    config, _ = load_run_config(config_name, list(overrides))
    if config.torch_threads > 0:
        torch.set_num_threads(config.torch_threads)
    with threadpool_limits(limits=1, user_api="blas"):
        world = GraspWorld(config.world, config.conditions())
        M = len(world.conditions)
        stage = config.stage2
        setup = setup_training(dataclasses.replace(config, sampling_workers=workers[0]), world)
        first, policy_opt = setup.image_agent, setup.policy_opt
        agents = {workers[0]: first}
        for n in workers[1:]:
            agents[n] = make_agents(dataclasses.replace(config, sampling_workers=n), world)[1]
        algorithm = make_stage_algorithm(config, 1, first, setup, setup.initial)
        algorithm.iteration()  # iteration 0
        state = algorithm.state_dict()
        results: dict[str, Any] = {"config": config_name, "conditions": M,
                                   "samples_per_iteration": stage.samples_per_iteration,
                                   "torch_threads": torch.get_num_threads(),
                                   "iteration_s": {}, "sampling_s": {}, "evaluation_s": {}}
        for n in workers:
            agent = agents[n]
            algorithm = make_stage_algorithm(config, 1, agent, setup, setup.initial)
            algorithm.load_state_dict(copy.deepcopy(state))
            if isinstance(agent, ParallelGraspAgent):  # start the workers outside the timing
                agent.sample_batch([], [])
            render_before = agent.render_seconds
            start = time.perf_counter()
            algorithm.iteration()
            wall = time.perf_counter() - start
            timings = dict(algorithm.last_timings)
            timings["rendering"] = agent.render_seconds - render_before
            timings["sampling"] -= timings["rendering"]
            results["iteration_s"][str(n)] = round(wall, 2)
            results["sampling_s"][str(n)] = round(timings["sampling"] + timings["rendering"], 2)
            if n == workers[0]:
                results["phases_s"] = {p: round(timings.get(p, 0.0), 2) for p in PHASES}
                results["phase_share"] = {p: round(timings.get(p, 0.0) / wall, 3)
                                          for p in PHASES}
                s_step = policy_opt.last_timings
                images = policy_opt.steps_taken * config.policy.batch_size
                results["s_step_images_per_s"] = round(images / sum(s_step.values()), 1)
                results["s_step_adam_images_per_s"] = round(images / s_step["adam"], 1)
                results["s_step_prepare_s"] = round(s_step["prepare"], 2)
            start = time.perf_counter()
            evaluate_policy(policy_opt.policy, agent, EVALUATION_TRIALS, config.placement,
                            progress=False)
            results["evaluation_s"][str(n)] = round(time.perf_counter() - start, 2)
            if hasattr(agent, "close"):
                agent.close()
        obs = np.random.default_rng(0).uniform(0, 1, (config.policy.batch_size, first.dO))
        inputs = torch.as_tensor(obs, dtype=torch.float32)
        bare = _bare_images_per_s(policy_opt.policy.network, inputs, config.policy.batch_size)
        results["bare_images_per_s"] = round(bare, 1)
        results["s_step_vs_bare"] = round(results["s_step_images_per_s"] / bare, 3)
        frames = np.concatenate([first.sample(policy_opt.policy, m, np.random.default_rng(m),
                                              noisy=False).obs[::3] for m in range(M)])
        policy = policy_opt.policy
        real = torch.as_tensor((frames - policy.obs_mean) / policy.obs_std, dtype=torch.float32)
        results.update(_denormal_figures(policy.network, real, config.policy.batch_size))
        lo, hi = str(workers[0]), str(workers[-1])
        results["parallel_speedup"] = {
            "iteration": round(results["iteration_s"][lo] / results["iteration_s"][hi], 3),
            "sampling": round(results["sampling_s"][lo] / results["sampling_s"][hi], 3),
            "evaluation": round(results["evaluation_s"][lo] / results["evaluation_s"][hi], 3)}
        world.close()
    return results


def run_whole(config_name: str = "sphere_cylinder_cube",
              overrides: tuple[str, ...] = ()) -> dict[str, Any]:
    """Train ``config_name`` from an empty cache, then again with the cache warm.

    Returns:
        Per cache (``empty``, ``warm``) the run's phases in seconds (``timings.json``) and its
        final success per condition.
    """
    from pipelines.visuomotor.config import load_run_config
    from pipelines.visuomotor.train import train

    config, _ = load_run_config(config_name, list(overrides))
    results: dict[str, Any] = {"config": config_name, "workers": config.workers}
    before = os.environ.get("GPS_GRASP_CACHE")
    with tempfile.TemporaryDirectory() as tmp:
        os.environ["GPS_GRASP_CACHE"] = str(Path(tmp) / "cache")
        try:
            for cache in ("empty", "warm"):
                out = Path(tmp) / cache
                train(config, out, progress=False)
                evaluation = json.loads((out / "evaluation.json").read_text())
                results[cache] = {
                    "phases_s": json.loads((out / "timings.json").read_text()),
                    "success": [c["success_rate"] for c in evaluation["conditions"]]}
        finally:
            if before is None:
                os.environ.pop("GPS_GRASP_CACHE", None)
            else:
                os.environ["GPS_GRASP_CACHE"] = before
    return results
