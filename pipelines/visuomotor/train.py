"""``gps train``: the visuomotor MDGPS pipeline of Beltran-Hernandez et al., top to bottom.

1. Stage 1 trains one local linear-Gaussian controller per condition (object × placement)
   without vision, with the trajectory-only algorithm, until every condition's samples reach
   the target success rate or the iteration budget ends (Beltran-Hernandez et al.: 15 iterations).
2. Stage 2 runs MDGPS: the same controllers, now KL-constrained to the linearised CNN
   policy, which each S-step trains on camera images, robot state and grasp posture
   (Beltran-Hernandez et al.: 3 iterations). The CNN's conv layers start from the distance
   regressor.
3. The final CNN policy is evaluated on the training conditions.

A run whose stages all use trajectory-only algorithms (``traj_opt``, ``pilqr``) trains no CNN:
both stages run on the state-only agent, no ``policy.pt`` is written, and the evaluation rolls
out each condition's final local controller instead (``evaluation.json`` says so under
``"policy"``).

A run directory holds ``config.yaml`` (resolved), ``metrics.jsonl`` (one line per iteration),
``checkpoint.pt`` (after every iteration, atomic), ``stage1_rollouts.npz`` (stage 1's
rollouts, :mod:`pipelines.visuomotor.rollouts`), ``policy.pt``, ``evaluation.json`` and
``learning_curve.png``. ``--resume`` continues from the checkpoint and ends with the same
policy as an uninterrupted run with the same seed.
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import torch
from threadpoolctl import threadpool_limits
from torch import nn
from tqdm import tqdm

from envs.agent import GraspAgent
from envs.parallel import ParallelGraspAgent
from envs.world import GraspWorld
from gps.algorithms import GPSAlgorithm, make_algorithm
from gps.algorithms.registry import algorithm_class
from gps.controllers.initializers import init_lqr
from gps.controllers.linear_gaussian import LinearGaussianController
from gps.cost import ActionCost, EndEffectorCost, GraspCost, SumCost
from gps.policy_opt import ObservationShift, TorchPolicyOpt, TorchPolicyOptConfig
from gps.utils.errors import CheckpointError, InputError
from gps.utils.io import atomic_write_text
from gps.utils.log import log_line
from gps.utils.numerics import flush_denormals, torch_threads
from models.cnn_policy import CNNPolicy
from pipelines.evaluation.tables import object_label
from pipelines.visuomotor.checkpoint import load_checkpoint, save_checkpoint
from pipelines.visuomotor.config import RunConfig
from pipelines.visuomotor.evaluate import evaluate_policy
from pipelines.visuomotor.plots import plot_learning_curve
from pipelines.visuomotor.policy import FlatCNN, save_policy
from pipelines.visuomotor.rollouts import ROLLOUTS_FILE, append_rollouts
from pipelines.visuomotor.rundir import prepare_run_dir
from pipelines.visuomotor.tensorboard import TensorBoardLog

__all__ = ["TrainingSetup", "build_cost", "make_agents", "make_policy_opt", "make_stage_algorithm",
           "pretrained_regressor", "setup_training", "train", "trains_policy"]


def build_cost(config: RunConfig) -> SumCost:
    """Beltran-Hernandez et al. eq. (1)-(2) from the run's cost settings."""
    c = config.cost
    return SumCost([EndEffectorCost(c.eef), ActionCost(c.action), GraspCost(c.grasp)])


class _ProgressAgent:
    """Wraps an agent to advance a progress bar after every rollout (or batch of them)."""

    def __init__(self, agent: GraspAgent, bar: tqdm):
        self.agent, self.bar = agent, bar
        self.dX, self.dU, self.dO = agent.dX, agent.dU, agent.dO
        self.T, self.conditions = agent.T, agent.conditions
        self.state_columns = agent.state_columns

    def sample(self, policy, condition, rng, noisy=True):
        sample = self.agent.sample(policy, condition, rng, noisy)
        self.bar.update(1)
        return sample

    def sample_batch(self, requests, seeds, noisy=True):
        if not isinstance(self.agent, ParallelGraspAgent):
            return [self.sample(p, m, np.random.default_rng(s), noisy)
                    for (p, m), s in zip(requests, seeds, strict=True)]
        samples = self.agent.sample_batch(requests, seeds, noisy)
        self.bar.update(len(samples))
        return samples


def make_agents(config: RunConfig, world: GraspWorld) -> tuple[GraspAgent, GraspAgent]:
    """The run's state-only (stage 1) and image (stage 2) agents, parallel if configured."""
    def agent(images: bool) -> GraspAgent:
        posture = config.policy.observe_posture
        if config.workers > 1:
            return ParallelGraspAgent(world, images, config.placement, posture,
                                      config.workers, config.sampling_pool)
        return GraspAgent(world, images, config.placement, posture)
    return agent(False), agent(True)


def _network_factory(config: RunConfig, progress: bool, timings: dict[str, float] | None):
    def factory(dO: int, dU: int) -> nn.Module:
        cnn = CNNPolicy(config.network)
        if config.policy.pretrained_conv:
            regressor = pretrained_regressor(config, progress, timings)
            cnn.load_conv_from(regressor)
            if config.network.object_points:
                from pipelines.pretrain.regressor import OBJECT_ROWS

                cnn.load_object_head_from(regressor, OBJECT_ROWS[config.policy.pretrain_targets])
            if not config.policy.train_vision:
                frozen = [cnn.trunk] + ([cnn.object_head] if cnn.object_head is not None else [])
                for module in frozen:
                    module.requires_grad_(False)
        return FlatCNN(cnn)
    return factory


def pretrained_regressor(config: RunConfig, progress: bool = True,
                         timings: dict[str, float] | None = None) -> nn.Module:
    """The run's pretrained distance regressor (trained and cached on first use).

    ``timings`` receives the seconds of the data set and the training when they run.
    """
    from pipelines.pretrain.regressor import load_or_train_regressor

    return load_or_train_regressor(config.pretraining, progress, workers=config.workers,
                                   timings=timings)


def make_policy_opt(config: RunConfig, agent: GraspAgent, progress: bool = False,
                    timings: dict[str, float] | None = None) -> TorchPolicyOpt:
    """The S-step optimiser of the CNN policy on ``agent``'s observations.

    The conv layers (and the object head) start from the distance regressor; with
    ``policy.posture_augmentation`` every batch's posture is shifted by a random planner error.
    """
    n_image = config.network.image_numbers
    opt_config = TorchPolicyOptConfig(iterations=config.policy.iterations,
                                      batch_size=config.policy.batch_size,
                                      learning_rate=config.policy.learning_rate,
                                      device=config.policy.device,
                                      excluded_obs_indices=tuple(range(n_image)),
                                      seed=config.seed, progress=progress)
    directions = agent.posture_shift_directions()
    shift = None
    if config.policy.posture_augmentation and directions is not None:
        shift = ObservationShift(directions, np.asarray(config.placement.posture_error))
    return TorchPolicyOpt(opt_config, agent.dO, GraspWorld.dU,
                          _network_factory(config, progress, timings), shift)


class TrainingSetup(NamedTuple):
    """What a run builds on its world before the first iteration.

    Attributes:
        cost: Eq. (1)-(2) of the run.
        state_agent: The state-only agent (stage 1).
        image_agent: The agent with camera images (stage 2).
        initial: One initial controller per condition.
        policy_opt: The CNN policy's S-step optimiser.
    """

    cost: SumCost
    state_agent: GraspAgent
    image_agent: GraspAgent
    initial: list[LinearGaussianController]
    policy_opt: TorchPolicyOpt


def setup_training(config: RunConfig, world: GraspWorld, progress: bool = False,
                   timings: dict[str, float] | None = None) -> TrainingSetup:
    """World → cost, agents, initial controllers and the policy optimiser of a run.

    ``timings`` receives the seconds of the regressor's data set and training if they run.
    """
    T, dU = config.world.episode_steps, GraspWorld.dU
    state_agent, image_agent = make_agents(config, world)
    initial = [init_lqr(world.reset(m), T, dU, config.init) for m in range(len(world.conditions))]
    return TrainingSetup(build_cost(config), state_agent, image_agent, initial,
                         make_policy_opt(config, image_agent, progress, timings))


def make_stage_algorithm(config: RunConfig, stage: int, agent: Any, setup: TrainingSetup,
                         controllers: list[LinearGaussianController]) -> GPSAlgorithm:
    """The algorithm of stage ``stage`` (0 or 1) on ``agent``, from ``controllers``.

    Every algorithm gets the policy optimiser (those without a global policy ignore it), its
    stage's settings, and the seed ``config.seed + stage``.
    """
    settings = (config.stage1, config.stage2)[stage]
    alg_config = settings.algorithm_config(len(setup.initial), config.dynamics,
                                           config.seed + stage)
    return make_algorithm(settings.algorithm, agent, setup.cost, alg_config, controllers,
                          setup.policy_opt)


def trains_policy(config: RunConfig) -> bool:
    """True if a stage of the run trains the global (CNN) policy."""
    return any(algorithm_class(stage.algorithm).requires_policy
               for stage in (config.stage1, config.stage2))


def train(config: RunConfig, out: Path, resume: bool = False, progress: bool = True
          ) -> Path | None:
    """Run the whole pipeline into the run directory ``out``.

    Returns:
        The path of ``policy.pt``, or None for a run that trains no global policy (see
        :func:`trains_policy`).

    NumPy's BLAS runs single-threaded here: the control maths works on matrices of tens of
    rows, where threads only add synchronisation, and on a busy 2-core machine a threaded
    BLAS made the GMM fits 5–20× slower (measured).

    Raises:
        RunDirError: ``out`` cannot hold this run (see
            :func:`pipelines.visuomotor.rundir.prepare_run_dir`).
    """
    flush_denormals()
    with torch_threads(config.torch_threads or None), \
            threadpool_limits(limits=1, user_api="blas"):
        return _train(config, out, resume, progress)


def _train(config: RunConfig, out: Path, resume: bool, progress: bool) -> Path | None:
    """The run top to bottom: open it, set it up, the two stages, the evaluation."""
    started = time.perf_counter()
    world, state = _open_run(config, out, resume)
    phases: dict[str, float] = {}
    try:
        torch.manual_seed(config.seed)
        setup = setup_training(config, world, progress, phases)
    except BaseException:
        world.close()
        raise
    run: _Run | None = None
    try:
        run = _Run(config, out, setup, _condition_names(config), progress)
        if state is not None:
            run.resume(state)
        with_policy = trains_policy(config)
        stages = [setup.state_agent, setup.image_agent if with_policy else setup.state_agent]
        controllers, priors = setup.initial, None
        for s, agent in enumerate(stages):
            tic = time.perf_counter()
            algorithm = run.stage(s, agent, controllers, priors)
            phases[f"stage{s + 1}_s"] = time.perf_counter() - tic
            if isinstance(agent, ParallelGraspAgent) and agent is not stages[-1]:
                agent.close()  # the last stage's agent serves the evaluation
            controllers, priors = algorithm.controllers, algorithm.dynamics_priors
        tic = time.perf_counter()
        policy_path = run.evaluate(stages[-1], controllers if not with_policy else None)
        phases["evaluation_s"] = time.perf_counter() - tic
    finally:
        for agent in (setup.state_agent, setup.image_agent):
            if isinstance(agent, ParallelGraspAgent):
                agent.close()
        world.close()
        if run is not None and run.board is not None:
            run.board.close()
    phases["total_s"] = time.perf_counter() - started
    atomic_write_text(out / "timings.json", json.dumps({k: round(v, 2)
                                                        for k, v in phases.items()}, indent=2))
    log_line("phases: " + ", ".join(f"{k[:-2].replace('_', ' ')} {v:.0f} s"
                                    for k, v in phases.items()))
    return policy_path


def _open_run(config: RunConfig, out: Path, resume: bool
              ) -> tuple[GraspWorld, dict[str, Any] | None]:
    """The run's world and, when resuming, its checkpoint (the run directory checked)."""
    world = GraspWorld(config.world, config.conditions())
    try:
        check_reach(config, world)
        resuming = prepare_run_dir(out, config, resume)
        return world, load_checkpoint(out / "checkpoint.pt") if resuming else None
    except BaseException:
        world.close()
        raise


def _condition_names(config: RunConfig) -> list[str]:
    """Log and plot labels of the conditions: the object, and its position with several."""
    return [object_label(c.object) + (f"@{i % len(config.positions)}"
                                      if len(config.positions) > 1 else "")
            for i, c in enumerate(config.conditions())]


class _Run:
    """The state a run carries from one step to the next: records, checkpoint, resumption."""

    def __init__(self, config: RunConfig, out: Path, setup: TrainingSetup, names: list[str],
                 progress: bool):
        self.config, self.out, self.setup, self.names = config, out, setup, names
        self.progress = progress
        self.checkpoint = out / "checkpoint.pt"
        self.records: list[dict[str, Any]] = []
        self.start = {"stage": 0, "iteration": 0}
        self.state: dict[str, Any] | None = None
        self.board = (TensorBoardLog(Path(config.tensorboard) / out.resolve().name)
                      if config.tensorboard else None)

    def resume(self, state: dict[str, Any]) -> None:
        """Continue from a checkpoint: its records now, its algorithm state at its stage."""
        try:
            self.start = {"stage": int(state["stage"]), "iteration": int(state["iteration"])}
            self.records = list(state["records"])
        except (KeyError, TypeError, ValueError) as err:
            raise CheckpointError(f"{self.checkpoint} is not a training checkpoint of this "
                                  f"version of gps-grasp (no {err})") from err
        self.state = state
        _write_metrics(self.out, self.records)

    def stage(self, s: int, agent: GraspAgent, controllers: list[LinearGaussianController],
              priors: Any) -> GPSAlgorithm:
        """Stage ``s`` (0 or 1) from ``controllers``: its iterations, each checkpointed."""
        config = self.config
        name, stage = f"stage{s + 1}", (config.stage1, config.stage2)[s]
        bar = tqdm(total=stage.iterations * stage.samples_per_iteration, desc=f"{name} rollouts",
                   unit="rollout", disable=None if self.progress else True, leave=False)
        algorithm = make_stage_algorithm(config, s, _ProgressAgent(agent, bar), self.setup,
                                         controllers)
        if s < self.start["stage"]:
            bar.close()
            return algorithm  # finished before the checkpoint: its controllers are loaded later
        log_line(f"{name}: {stage.algorithm}, up to {stage.iterations} iterations of "
                 f"{stage.samples_per_iteration} rollouts"
                 + (", the CNN sees the image" if agent.images else ", state only"))
        if priors is not None:
            algorithm.dynamics_priors = priors
        first = self._restore(algorithm, s)
        bar.update(first * stage.samples_per_iteration)
        for it in range(first, stage.iterations):
            if _reached(self.records, name, stage.target_success):
                break
            self._iteration(algorithm, agent, s, it)
        bar.close()
        return algorithm

    def _restore(self, algorithm: GPSAlgorithm, s: int) -> int:
        """Load the checkpoint's algorithm state into stage ``s``'s; the first iteration to run."""
        if self.state is None or s != self.start["stage"]:
            return 0
        try:
            algorithm.load_state_dict(self.state["algorithm"])
        except (KeyError, TypeError, ValueError, RuntimeError) as err:
            raise CheckpointError(f"{self.checkpoint} does not match this run's algorithm "
                                  f"and networks ({type(err).__name__}: "
                                  f"{str(err).splitlines()[0][:160]})") from err
        self.state = None
        return self.start["iteration"]

    def _iteration(self, algorithm: GPSAlgorithm, agent: GraspAgent, s: int, it: int) -> None:
        """One iteration: run it, record it, checkpoint it, log it."""
        config, stage = self.config, (self.config.stage1, self.config.stage2)[s]
        tic, render_before = time.perf_counter(), agent.render_seconds
        info = algorithm.iteration()
        timings = dict(algorithm.last_timings)
        timings["rendering"] = agent.render_seconds - render_before
        timings["sampling"] -= timings["rendering"]
        record = {"stage": f"stage{s + 1}", "iteration": it,
                  "wall_s": time.perf_counter() - tic,
                  "cost": info.sample_cost.tolist(), "success": info.success_rate.tolist(),
                  "step_mult": info.step_mult.tolist(), "kl": info.kl.tolist(),
                  "eta": info.eta.tolist(), **{f"{k}_s": v for k, v in timings.items()}}
        if agent.images and config.evaluation.policy_trials > 0:
            tic = time.perf_counter()
            record["policy_success"] = _policy_success(config, self.setup.policy_opt, agent, s,
                                                       it)
            record["policy_evaluation_s"] = time.perf_counter() - tic
        self.records.append(record)
        if s == 0:
            append_rollouts(self.out / ROLLOUTS_FILE, algorithm.last_samples, it)
        # the stage's algorithm state after iteration ``it``: a resumed run rebuilds this
        # stage's algorithm, loads it and goes on with iteration ``it + 1``. The metrics
        # file is rewritten from the checkpoint's records, so a kill between the two
        # writes leaves nothing a resume does not repair.
        save_checkpoint(self.checkpoint, {"stage": s, "iteration": it + 1,
                                          "records": self.records,
                                          "algorithm": algorithm.state_dict()})
        _write_metrics(self.out, self.records)
        if self.board is not None:
            self.board.write(len(self.records) - 1, record, self.names)
        log_line(iteration_line(record, stage.iterations, self.names))

    def evaluate(self, agent: GraspAgent,
                 controllers: list[LinearGaussianController] | None) -> Path | None:
        """Save and evaluate the CNN (or, with ``controllers``, the local controllers).

        Returns:
            The path of ``policy.pt``, or None when the local controllers were evaluated.
        """
        config, out = self.config, self.out
        evaluation = config.evaluation
        placement = evaluation.placement or config.placement
        if controllers is None:
            policy_opt = self.setup.policy_opt
            policy_path: Path | None = save_policy(out / "policy.pt", policy_opt, config)
            results = evaluate_policy(policy_opt.policy, agent, evaluation.trials, placement,
                                      seed=config.seed, progress=self.progress)
            results["policy"] = "cnn"
        else:
            log_line(f"no stage trains the CNN ({config.stage1.algorithm}, "
                     f"{config.stage2.algorithm}): evaluating the local controllers")
            policy_path = None
            results = evaluate_policy(list(controllers), agent, evaluation.trials, placement,
                                      seed=config.seed, progress=self.progress)
            results["policy"] = "local controllers"
        atomic_write_text(out / "evaluation.json", json.dumps(results, indent=2))
        log_line("evaluation: " + ", ".join(
            f"{n} {c['success_rate']:.0%}"
            for n, c in zip(self.names, results["conditions"], strict=True))
            + f" ({evaluation.trials} trials each)")
        plot_learning_curve(self.records, out / "learning_curve.png", self.names)
        return policy_path


def check_reach(config: RunConfig, world: GraspWorld) -> None:
    """Refuse positions whose placement region leaves the table or the arm's reach.

    Raises:
        InputError: The message names the position and the corner at fault.
    """
    hx, hy = (0.5 * side + 2.0 * config.placement.jitter for side in config.placement.region)
    for x, y in config.positions:
        for cx, cy in ((x - hx, y - hy), (x - hx, y + hy), (x + hx, y - hy), (x + hx, y + hy)):
            why = world.unreachable((cx, cy))
            if why is not None:
                raise InputError(f"position ({x}, {y}) with placement.region "
                                 f"{list(config.placement.region)}: corner {why}")


def _policy_success(config: RunConfig, policy_opt: TorchPolicyOpt, agent: GraspAgent,
                    stage: int, iteration: int) -> list[float]:
    """The global policy's success per condition, noise-free, placed as in training.

    Its own seed per iteration, so the training's random streams are untouched.
    """
    results = evaluate_policy(policy_opt.policy, agent, config.evaluation.policy_trials,
                              config.placement, progress=False,
                              seed=int(np.random.SeedSequence([config.seed, stage, iteration])
                                       .generate_state(1)[0]))
    return [c["success_rate"] for c in results["conditions"]]


def _write_metrics(out: Path, records: list[dict[str, Any]]) -> None:
    atomic_write_text(out / "metrics.jsonl", "".join(json.dumps(r) + "\n" for r in records))


def iteration_line(record: dict[str, Any], iterations: int, names: list[str]) -> str:
    """One training-log line of an iteration's record (see ``metrics.jsonl``)."""
    success = " ".join(f"{n} {v:.2f}" for n, v in zip(names, record["success"], strict=True))
    if "policy_success" in record:
        success += " | policy " + " ".join(
            f"{n} {v:.2f}" for n, v in zip(names, record["policy_success"], strict=True))
    phases = ", ".join(f"{k[:-2].replace('_', ' ')} {v:.1f}" for k, v in record.items()
                       if k.endswith("_s") and k != "wall_s" and v >= 0.05)
    return (f"{record['stage']} iteration {record['iteration'] + 1}/{iterations} | success "
            f"{success} | cost {np.mean(record['cost']):.4g} | KL {np.mean(record['kl']):.3g} "
            f"| step {np.mean(record['step_mult']):.3g} | {record['wall_s']:.1f} s ({phases})")


def _reached(records: list[dict[str, Any]], stage: str, target: float | None) -> bool:
    """True if the stage's last iteration met ``target`` on every condition."""
    mine = [r for r in records if r["stage"] == stage]
    return target is not None and bool(mine) and min(mine[-1]["success"]) >= target
