"""GPS against PPO and SAC (stable-baselines3): grasp success versus environment steps.

Both sides face the same task: ``BaxterGrasp-v0`` with the run config's object and
placement (the object drawn anew in the placement region every episode), the same 100-step
torque episodes and the same success check (close, retract, still held). The baselines get
the state-only observation (the GPS state x and the true grasp posture, no image) — the
easier problem: GPS's final policy sees the image and a posture with the planner's error —
and Beltran-Hernandez et al.'s cost (or the shaped reward of ``BaxterGraspEnv``) as reward.

The curves count environment steps (policy steps of 1/40 s; the closing and retraction
after each episode are the same for everyone and not counted). GPS's curve is the success
of each iteration's rollouts, read from the run's ``metrics.jsonl``; a baseline's is the
success of its training episodes in windows of ``window`` steps (stochastic actions, as the
GPS rollouts are noisy too).
"""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path
from typing import Any

import numpy as np

from gps.utils.io import atomic_write_text
from gps.utils.plotting import pyplot, save_figure
from pipelines.visuomotor.rollouts import ROLLOUTS_FILE

__all__ = ["ALGORITHMS", "PRESETS", "baseline_job", "baseline_name", "gps_curve", "mean_curve",
           "preset_hyperparameters", "run_baselines", "run_efficiency", "setting_label",
           "steps_to",
           "write_efficiency"]

ALGORITHMS = ("ppo", "sac", "rlpd")
"""Baselines the benchmark runs: stable-baselines3's PPO and SAC, and RLPD (SAC with the GPS
run's stage-1 rollouts as prior data, :mod:`pipelines.baselines.rlpd`)."""

PRESETS = ("default", "zoo")
"""Hyperparameter presets of the baselines: stable-baselines3's defaults, or RL Zoo's."""


def preset_hyperparameters(algorithm: str, preset: str) -> tuple[dict[str, Any], int]:
    """Constructor keyword arguments and the number of parallel environments of a preset.

    ``zoo`` is RL Baselines3 Zoo's tuned setting (Raffin 2020, ``hyperparams/ppo.yml`` and
    ``sac.yml``) for ``ReacherBulletEnv-v0``, the zoo's torque-controlled PyBullet reaching
    task (it has no 7-DoF torque reaching entry): for PPO 8 environments, rollouts of 512
    steps, 20 epochs of minibatches of 64, learning rate 3e-5, clip range falling linearly
    from 0.4, GAE λ 0.9, gSDE exploration resampled every 4 steps from ``log_std_init``
    −2.7, ReLU networks of 256 × 256 without orthogonal initialisation; for SAC the zoo's
    PyBullet defaults: learning rate 7.3e-4, buffer 300 000, batch 256, γ 0.98, τ 0.02,
    8 gradient steps every 8 steps after 10 000 random ones, gSDE from ``log_std_init`` −3,
    networks of 400 × 300, automatic entropy coefficient.
    """
    if preset not in PRESETS:
        raise ValueError(f"unknown preset {preset!r}; expected one of {PRESETS}")
    if algorithm == "rlpd":
        return _RLPD_PAPER, 1
    if preset == "default":
        return {}, 1
    from torch import nn

    if algorithm == "ppo":
        return {"n_steps": 512, "batch_size": 64, "gamma": 0.99, "gae_lambda": 0.9,
                "n_epochs": 20, "ent_coef": 0.0, "use_sde": True, "sde_sample_freq": 4,
                "max_grad_norm": 0.5, "vf_coef": 0.5, "learning_rate": 3e-5,
                "clip_range": _linear(0.4),
                "policy_kwargs": {"log_std_init": -2.7, "ortho_init": False,
                                  "activation_fn": nn.ReLU,
                                  "net_arch": {"pi": [256, 256], "vf": [256, 256]}}}, 8
    return {"learning_rate": 7.3e-4, "buffer_size": 300_000, "batch_size": 256,
            "ent_coef": "auto", "gamma": 0.98, "tau": 0.02, "train_freq": 8,
            "gradient_steps": 8, "learning_starts": 10_000, "use_sde": True,
            "policy_kwargs": {"log_std_init": -3.0, "net_arch": [400, 300]}}, 1


_RLPD_PAPER: dict[str, Any] = {
    "learning_rate": 3e-4, "buffer_size": 1_000_000, "batch_size": 256, "gamma": 0.99,
    "tau": 0.005, "train_freq": 1, "gradient_steps": 20, "learning_starts": 1000,
    "ent_coef": "auto_1.0", "target_entropy": -3.5, "critic_subset": 2,
    "policy_kwargs": {"net_arch": [256, 256], "n_critics": 10}}
"""RLPD's settings for every preset (Ball et al. 2023, Table 4; RL Zoo has no RLPD entry):
learning rate 3e-4, batch 256 (half prior data), γ 0.99, τ 0.005, 20 critic updates per
environment step, 10 layer-normalised critics with targets over random pairs, ReLU
networks of 256 × 256, the temperature from 1.0 with target entropy −dim(A)/2. The online
buffer must hold a few episodes before the first update: here 1000 steps (10 episodes) of
random actions."""


def _linear(start: float) -> Any:
    """RL Zoo's ``lin_<start>`` schedule: ``start`` times the remaining progress."""
    return lambda progress: start * progress


def gps_curve(run_dir: Path) -> list[tuple[int, float]]:
    """``(environment steps so far, mean rollout success)`` after each GPS iteration."""
    from pipelines.visuomotor.config import load_run_config

    config, _ = load_run_config(str(Path(run_dir) / "config.yaml"))
    M, T = len(config.conditions()), config.world.episode_steps
    stages = {"stage1": config.stage1, "stage2": config.stage2}
    steps, curve = 0, []
    for line in (Path(run_dir) / "metrics.jsonl").read_text().splitlines():
        record = json.loads(line)
        per_condition = max(1, stages[record["stage"]].samples_per_iteration // M)
        steps += per_condition * M * T
        curve.append((steps, float(np.mean(record["success"]))))
    return curve


def mean_curve(curves: list[list[tuple[int, float]]]) -> tuple[np.ndarray, np.ndarray]:
    """The mean of several ``(steps, value)`` curves on the union of their step counts.

    Each curve is interpolated linearly between its points and held at its ends.
    """
    grid = np.unique(np.concatenate([[s for s, _ in c] for c in curves]))
    return grid, np.mean([np.interp(grid, [s for s, _ in c], [v for _, v in c])
                          for c in curves], axis=0)


def steps_to(curve: list[tuple[int, float]], level: float = 0.9) -> int | None:
    """The first step count at which the curve reaches ``level`` (None: never)."""
    return next((s for s, v in curve if v >= level), None)


def baseline_job(algorithm: str, run_config: dict[str, Any], budget: int, seed: int,
                 window: int = 5000, threads: int | None = 1,
                 hyperparameters: dict[str, Any] | None = None, preset: str = "default",
                 reward: str = "cost", checkpoint: str | None = None,
                 checkpoint_every: int = 20_000, tensorboard: str | None = None,
                 prior: str | None = None) -> dict[str, Any]:
    """Train one baseline for ``budget`` steps on the task of ``run_config`` (its first object).

    The ``preset``'s hyperparameters (:func:`preset_hyperparameters`), updated by
    ``hyperparameters`` (keyword arguments of the ``PPO``/``SAC``/``RLPD`` constructor; a
    nested dict such as ``policy_kwargs`` updates the preset's key by key). PPO collects
    whole rollouts of ``n_steps`` (default 2048) in each environment, so its budget rounds up
    to a multiple of that. Actions are rescaled to [-1, 1] (the effort limits), and PPO
    normalises observations and rewards (``VecNormalize``), as RL Zoo does for continuous
    control. ``reward`` is ``BaxterGraspEnv``'s (``cost`` or ``shaped``).

    With ``checkpoint`` (a file), the job saves its state there every ``checkpoint_every``
    steps and at the end (:mod:`pipelines.baselines.checkpoint`), and resumes from it when it
    exists. A resumed job reseeds its environments and samplers with ``seed`` plus the steps
    done, so resuming from one checkpoint always gives the same result (not the result an
    uninterrupted job would have given); the episodes under way at the checkpoint are lost,
    and ``episodes`` counts the finished ones. With ``tensorboard`` (a folder),
    stable-baselines3 writes its TensorBoard log there as ``<ALGO>-seed<N>_1``, beside a GPS
    run's (``gps train --tensorboard``).

    RLPD needs ``prior``, a GPS run's ``stage1_rollouts.npz``. Its steps count against the
    budget as GPS counts them (every stage-1 rollout's ``T`` steps): RLPD runs ``budget``
    minus those online, and its curve counts both.

    The final model is then scored as a GPS run's final policy is
    (:func:`pipelines.baselines.sb3.evaluate_model`: the run config's evaluation trials,
    noise-free, the same placements for the same seed).

    Returns:
        ``{"method", "seed", "curve": [(steps, success), ...], "distance": [(steps, m),
        ...], "episodes", "env_steps", "wall_s", "evaluation"}``; ``distance`` is the mean
        RMS distance of the gripper's points from the posture's at the end of the window's
        episodes (before the closing), which says whether a baseline that never grasps
        learnt to reach; ``evaluation`` is ``evaluation.json``'s layout.
    """
    from gps.utils.numerics import torch_threads
    from pipelines.baselines import sb3
    from pipelines.visuomotor.config import run_config_from_dict

    if algorithm not in ALGORITHMS:
        raise ValueError(f"unknown baseline {algorithm!r}; expected one of {ALGORITHMS}")
    config = run_config_from_dict(run_config)
    rollouts, prior_steps = None, 0
    if algorithm == "rlpd":
        if prior is None:
            raise ValueError("rlpd needs prior=<a GPS run's stage1_rollouts.npz>")
        from pipelines.visuomotor.rollouts import load_rollouts

        rollouts = load_rollouts(Path(prior))
        prior_steps = int(rollouts["X"].shape[0] * rollouts["X"].shape[1])
        if prior_steps >= budget:
            raise ValueError(f"rlpd's budget of {budget} steps does not exceed its "
                             f"{prior_steps} prior steps ({prior})")
    budget -= prior_steps
    preset_kwargs, n_envs = preset_hyperparameters(algorithm, preset)
    callback = sb3.SuccessWindow(f"{algorithm} seed {seed}", budget, window, checkpoint,
                                 checkpoint_every)
    kwargs = {"seed": seed, "verbose": 0, "device": "cpu", "tensorboard_log": tensorboard,
              **_merged(preset_kwargs, hyperparameters or {})}
    with torch_threads(threads):
        model = sb3.make_model(algorithm, sb3.env_factory(config, reward), n_envs, seed, kwargs,
                               rollouts)
        done = _resume(model, callback, checkpoint, f"{algorithm} seed {seed}", budget, seed)
        if done < budget:
            model.learn(total_timesteps=budget - done, callback=callback,
                        reset_num_timesteps=done == 0,
                        tb_log_name=f"{algorithm.upper()}-seed{seed}")
            callback.save()
        wall_s = round(callback.progress()["elapsed"], 1)
        evaluation = sb3.evaluate_model(model, config)
    env = model.get_env()
    if env is not None:
        env.close()
    return {"method": algorithm.upper(), "seed": seed, "preset": preset, "reward": reward,
            "curve": [(s + prior_steps, v) for s, v in callback.curve],
            "distance": [(s + prior_steps, v) for s, v in callback.distance],
            "episodes": callback.episodes, "env_steps": int(model.num_timesteps) + prior_steps,
            "prior_steps": prior_steps, "hyperparameters": hyperparameters or {},
            "wall_s": wall_s, "evaluation": evaluation}


def _resume(model: Any, callback: Any, checkpoint: str | None, label: str, budget: int,
            seed: int) -> int:
    """Load ``checkpoint`` into the model and the callback if it exists; the steps done."""
    from gps.utils.log import log_line
    from pipelines.baselines.checkpoint import load_checkpoint, restore_checkpoint

    if checkpoint is None or not Path(checkpoint).exists():
        return 0
    state = load_checkpoint(checkpoint)
    restore_checkpoint(model, state)
    done = int(state["num_timesteps"])
    callback.resume(state["extra"], done)
    log_line(f"{label}: resumed at {done}/{budget} steps from {checkpoint}")
    model.set_random_seed(seed + done)
    return done


def write_efficiency(results: list[dict[str, Any]], out: Path,
                     level: float = 0.9) -> dict[str, Any]:
    """Write ``efficiency.csv``, ``efficiency.png`` and ``efficiency.json``; return the summary.

    The summary holds, per method, the steps each seed needed to reach ``level`` and the
    ratio of each baseline's mean to GPS's (or the budget it never reached ``level`` within).
    """
    out.mkdir(parents=True, exist_ok=True)
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(["method", "seed", "env_steps", "success"])
    for r in results:
        for steps, value in r["curve"]:
            writer.writerow([r["method"], r["seed"], steps, f"{value:.4f}"])
    atomic_write_text(out / "efficiency.csv", buf.getvalue())

    methods = list(dict.fromkeys(r["method"] for r in results))
    summary: dict[str, Any] = {"level": level, "methods": {}}
    for method in methods:
        mine = [r for r in results if r["method"] == method]
        reached = [steps_to(r["curve"], level) for r in mine]
        budget = max(r["curve"][-1][0] if r["curve"] else 0 for r in mine)
        summary["methods"][method] = {
            "seeds": [r["seed"] for r in mine], "steps_to_level": reached,
            "max_steps": budget, "final_success": [r["curve"][-1][1] if r["curve"] else None
                                                   for r in mine]}
    gps = [s for s in summary["methods"].get("GPS", {}).get("steps_to_level", []) if s]
    for method, entry in summary["methods"].items():
        if method == "GPS" or not gps:
            continue
        hits = [s for s in entry["steps_to_level"] if s is not None]
        if len(hits) == len(entry["steps_to_level"]):
            entry["ratio_to_gps"] = round(float(np.mean(hits)) / float(np.mean(gps)), 2)
        else:
            entry["ratio_to_gps"] = (f"{method} did not reach {level:.0%} within "
                                     f"{entry['max_steps']} steps on "
                                     f"{len(entry['steps_to_level']) - len(hits)} of "
                                     f"{len(entry['steps_to_level'])} seeds")
    atomic_write_text(out / "efficiency.json", json.dumps({"summary": summary,
                                                           "runs": results}, indent=1))
    _plot(results, methods, out / "efficiency.png", level)
    return summary


def _plot(results: list[dict[str, Any]], methods: list[str], path: Path, level: float) -> None:
    fig, ax = pyplot().subplots(figsize=(6.4, 3.8))
    for k, method in enumerate(methods):
        color = f"C{k}"
        mine = [r for r in results if r["method"] == method and r["curve"]]
        for r in mine:
            steps, values = zip(*r["curve"], strict=True)
            ax.plot(steps, values, color=color, alpha=0.3, lw=1)
        grid, mean = mean_curve([r["curve"] for r in mine])
        ax.plot(grid, mean, color=color, lw=2,
                label=f"{method} (mean of {len(mine)} seeds)")
    ax.axhline(level, color="gray", ls=":", lw=1)
    ax.set_xscale("log")
    ax.set_xlabel("environment steps (log)")
    ax.set_ylabel("grasp success of the rollouts")
    ax.set_ylim(-0.05, 1.05)
    ax.legend(fontsize=8)
    save_figure(fig, path)


def baseline_name(algorithm: str, seed: int, budget: int, preset: str, reward: str,
                  hyperparameters: dict[str, Any] | None = None) -> str:
    """File name of a finished baseline (the defaults keep their older names).

    Overridden ``hyperparameters`` add a key of their values, so each setting of a tuning
    pass is its own result.
    """
    from gps.utils.keys import content_key

    setting = "" if (preset, reward) == ("default", "cost") else f"-{preset}-{reward}"
    if hyperparameters:
        setting += f"-h{content_key(hyperparameters, length=8)}"
    return f"{algorithm}{setting}-seed{seed}-{budget}.json"


def setting_label(hyperparameters: dict[str, Any] | None, prefix: str = "") -> str:
    """``key=value`` of every overridden hyperparameter, dotted into nested dicts, sorted."""
    items = []
    for key, value in sorted((hyperparameters or {}).items()):
        if isinstance(value, dict):
            items.append(setting_label(value, f"{prefix}{key}."))
        else:
            items.append(f"{prefix}{key}={value}")
    return " ".join(items)


def _merged(base: dict[str, Any], update: dict[str, Any]) -> dict[str, Any]:
    """``base`` updated by ``update``, nested dicts merged key by key (neither is changed)."""
    out = dict(base)
    for key, value in update.items():
        out[key] = (_merged(out[key], value) if isinstance(value, dict)
                    and isinstance(out.get(key), dict) else value)
    return out


def run_efficiency(config_name: str, seeds: list[int], algorithms: list[str],
                   multiplier: float, out: Path, backend: Any,
                   gps_runs: list[Path] | None = None, window: int = 5000,
                   overrides: tuple[str, ...] = (), preset: str = "default",
                   reward: str = "cost", tensorboard: Path | None = None) -> dict[str, Any]:
    """Train (or read) GPS runs, then the baselines with ``multiplier`` × GPS's steps.

    Everything is resumable: GPS runs resume their checkpoints, and each finished baseline
    is kept in ``out/baselines/`` and not trained again. With ``tensorboard`` (a folder) the
    GPS runs and the baselines write their TensorBoard logs side by side in it.
    """
    from gps.utils.config import to_dict
    from pipelines.sweep.backends import Job
    from pipelines.sweep.sweep import train_job
    from pipelines.visuomotor.config import load_run_config

    out.mkdir(parents=True, exist_ok=True)
    board = [f"tensorboard={tensorboard}"] if tensorboard is not None else []
    configs = {s: load_run_config(config_name, [*overrides, *board], s)[0] for s in seeds}
    if gps_runs is None:
        gps_runs = [out / "gps" / f"{Path(config_name).stem}-seed{s}" for s in seeds]
        backend.run([Job(f"gps seed {s}", train_job, {"config": to_dict(configs[s]),
                                                      "out": str(d)})
                     for s, d in zip(seeds, gps_runs, strict=True)], desc="GPS training")
    results: list[dict[str, Any]] = []
    final = {}
    for s, run_dir in zip(seeds, gps_runs, strict=True):
        results.append({"method": "GPS", "seed": s, "curve": gps_curve(run_dir),
                        "run_dir": str(run_dir)})
        evaluation = json.loads((Path(run_dir) / "evaluation.json").read_text())
        final[s] = float(np.mean([c["success_rate"] for c in evaluation["conditions"]]))
    budget = int(multiplier * max(r["curve"][-1][0] for r in results))
    done_dir = out / "baselines"
    run_baselines(backend, done_dir, {
        baseline_name(algorithm, s, budget, preset, reward)[:-len(".json")]: {
            "algorithm": algorithm, "run_config": to_dict(configs[s]), "budget": budget,
            "seed": s, "window": window, "preset": preset, "reward": reward,
            "tensorboard": None if tensorboard is None else str(tensorboard),
            "prior": str(Path(run_dir) / ROLLOUTS_FILE) if algorithm == "rlpd" else None}
        for algorithm in algorithms
        for s, run_dir in zip(seeds, gps_runs, strict=True)})
    for algorithm in algorithms:
        for s in seeds:
            path = done_dir / baseline_name(algorithm, s, budget, preset, reward)
            results.append(json.loads(path.read_text()))
    summary = write_efficiency(results, out)
    summary["methods"]["GPS"]["final_cnn_policy_success"] = [final[s] for s in seeds]
    summary["budget_steps"] = budget
    summary["multiplier"] = multiplier
    atomic_write_text(out / "summary.json", json.dumps(summary, indent=1))
    return summary


def run_baselines(backend: Any, done_dir: Path, jobs: dict[str, dict[str, Any]]) -> None:
    """Train the baselines not yet in ``done_dir`` (name → :func:`baseline_job` arguments).

    Each result is written to ``done_dir/<name>.json`` as it finishes. A job checkpoints to
    ``done_dir/<name>.checkpoint.pt`` while it trains, so a killed benchmark resumes each
    unfinished baseline where it stopped; the checkpoint is deleted once the result is
    written.
    """
    from pipelines.sweep.backends import Job

    done_dir.mkdir(parents=True, exist_ok=True)
    pending = [Job(name, baseline_job, {**kwargs,
                                        "checkpoint": str(done_dir / f"{name}.checkpoint.pt")})
               for name, kwargs in jobs.items() if not (done_dir / f"{name}.json").exists()]

    def finished(job: Any, result: dict[str, Any]) -> None:
        atomic_write_text(done_dir / f"{job.name}.json", json.dumps(result))
        (done_dir / f"{job.name}.checkpoint.pt").unlink(missing_ok=True)

    backend.run(pending, desc="baselines", on_result=finished)
