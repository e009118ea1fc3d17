"""``gps bench algorithms``: every registered GPS algorithm on the same tasks and budget.

Each algorithm trains the visuomotor pipeline (:mod:`pipelines.visuomotor.train`) of a task
config, per seed, with the same stage budgets (iterations, rollouts per iteration, early
stop of stage 1) for everyone:

- an algorithm with a global policy runs stage 2, after a stage 1 of its trajectory-only
  counterpart (``warm_start``: ``traj_opt``, or ``pilqr`` for ``mdgps_pilqr``, as PILQR's
  MDGPS variant improves its local controllers by PILQR throughout);
- a trajectory-only algorithm runs both stages and trains no CNN; its row reports its local
  controllers instead.

Every run of one comparison shares one pretrained regressor (``policy.pretrain_seed``), so
the seeds vary the algorithm's randomness, not the vision. Reported per algorithm and task:
the rollouts until the iteration's mean sample success first reaches 90 % (stage 1 is the
same for every algorithm with the same warm start and may reach it before stage 2 begins),
the last iteration's sample success (stage 2's own), the final policy's success
(``evaluation.json``: the CNN, noise-free, placed as in training), and the training's wall
time (the iterations' ``wall_s``, evaluation excluded). PPO and SAC rows
(:func:`pipelines.baselines.efficiency.baseline_job`) can join on the first task, at a
multiple of the GPS runs' environment steps.
"""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path
from typing import Any

import numpy as np

from gps.utils.errors import InputError
from gps.utils.io import atomic_write_text
from gps.utils.plotting import pyplot, save_figure
from pipelines.baselines.efficiency import (
    baseline_name,
    gps_curve,
    mean_curve,
    run_baselines,
    setting_label,
    steps_to,
)
from pipelines.evaluation.statistics import SeedEstimate, estimate, separation
from pipelines.visuomotor.rollouts import ROLLOUTS_FILE

__all__ = ["algorithm_overrides", "algorithm_result", "run_algorithms", "summarise",
           "write_algorithms"]

LEVEL = 0.9
"""Sample success the "rollouts to" column counts to."""


def algorithm_overrides(algorithm: str, pretrain_seed: int = 0) -> list[str]:
    """The ``key=value`` overrides that make a task config train ``algorithm``."""
    from gps.algorithms.registry import algorithm_class

    cls = algorithm_class(algorithm)
    stage1 = getattr(cls, "warm_start", "traj_opt") if cls.requires_policy else algorithm
    return [f"stage1.algorithm={stage1}", f"stage2.algorithm={algorithm}",
            f"policy.pretrain_seed={pretrain_seed}"]


def algorithm_result(run_dir: Path, algorithm: str, task: str, seed: int) -> dict[str, Any]:
    """One finished run's row: its curve, rollouts to 90 %, final success, wall time."""
    from pipelines.visuomotor.config import load_run_config

    config, _ = load_run_config(str(run_dir / "config.yaml"))
    T = config.world.episode_steps
    curve = gps_curve(run_dir)
    records = [json.loads(line) for line in (run_dir / "metrics.jsonl").read_text().splitlines()]
    evaluation = json.loads((run_dir / "evaluation.json").read_text())
    reached = steps_to(curve, LEVEL)
    final = float(np.mean([c["success_rate"] for c in evaluation["conditions"]]))
    return {"method": algorithm, "task": task, "seed": seed, "curve": curve,
            "rollouts_to_level": None if reached is None else reached // T,
            "rollouts": curve[-1][0] // T if curve else 0,
            "final_policy": evaluation.get("policy", "cnn"), "final_success": final,
            "train_s": round(sum(r["wall_s"] for r in records), 1), "run_dir": str(run_dir)}


def summarise(results: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """One row per (task, method): means over seeds, and how many seeds reached 90 %.

    The final success also comes as an estimate over the seeds (mean, 95 % bootstrap
    interval, IQM from 5 seeds; :mod:`pipelines.evaluation.statistics`) and, per task,
    against the best method's: ``best``, ``below`` (intervals apart) or ``tied``.
    """
    rows = []
    keys = list(dict.fromkeys((r["task"], r["method"]) for r in results))
    for task, method in keys:
        mine = [r for r in results if r["task"] == task and r["method"] == method]
        hits = [r["rollouts_to_level"] for r in mine if r["rollouts_to_level"] is not None]
        finals = [r["final_success"] for r in mine if r.get("final_success") is not None]
        lasts = [r["curve"][-1][1] for r in mine if r["curve"]]
        rows.append({
            "task": task, "method": method, "seeds": [r["seed"] for r in mine],
            "reached": len(hits), "rollouts_to_level": float(np.mean(hits)) if hits else None,
            "rollouts": float(np.mean([r["rollouts"] for r in mine])),
            "last_sample_success": float(np.mean(lasts)) if lasts else None,
            "final_policy": mine[0].get("final_policy", "cnn"),
            "final_success": float(np.mean(finals)) if finals else None,
            "final_estimate": estimate(finals)._asdict() if finals else None,
            "train_s": float(np.mean([r["train_s"] for r in mine]))})
    for task in dict.fromkeys(r["task"] for r in rows):
        mine = [r for r in rows if r["task"] == task and r["final_estimate"] is not None]
        marks = separation([SeedEstimate(**r["final_estimate"]) for r in mine])
        for row, mark in zip(mine, marks, strict=True):
            row["versus_best"] = mark
    return rows


def _table(rows: list[dict[str, Any]]) -> str:
    lines = ["| task | method | seeds | rollouts to 90 % sample success | rollouts run | "
             "last iteration's sample success | final policy success, mean [95 % CI] | IQM | "
             "against the best | training wall time |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        n = len(r["seeds"])
        to = (f"{r['rollouts_to_level']:.0f}" + (f" ({r['reached']}/{n} seeds)"
                                                  if r["reached"] < n else "")
              if r["rollouts_to_level"] is not None else f"never (0/{n})")
        final, iqm = "—", "—"
        if r.get("final_estimate") is not None:
            e = SeedEstimate(**r["final_estimate"])
            final = e.format() + {"cnn": "", "local controllers": " (local controllers)"}.get(
                r["final_policy"], f" ({r['final_policy']})")
            iqm = "—" if e.iqm is None else f"{100 * e.iqm:.0f} %"
        versus = {"best": "best", "below": "below (resolved)",
                  "tied": "not resolved"}.get(r.get("versus_best", ""), "—")
        last = "—" if r["last_sample_success"] is None else f"{r['last_sample_success']:.0%}"
        lines.append(f"| {r['task']} | {r['method']} | {n} | {to} | {r['rollouts']:.0f} | "
                     f"{last} | {final} | {iqm} | {versus} | {r['train_s']:.0f} s |")
    return "\n".join(lines) + "\n"


def write_algorithms(results: list[dict[str, Any]], out: Path) -> list[dict[str, Any]]:
    """Write ``algorithms.{json,csv,md,png}`` into ``out``; return the summary rows."""
    out.mkdir(parents=True, exist_ok=True)
    rows = summarise(results)
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(["task", "method", "seed", "env_steps", "success"])
    for r in results:
        for steps, value in r["curve"]:
            writer.writerow([r["task"], r["method"], r["seed"], steps, f"{value:.4f}"])
    atomic_write_text(out / "algorithms.csv", buf.getvalue())
    atomic_write_text(out / "algorithms.md", _table(rows))
    atomic_write_text(out / "algorithms.json", json.dumps({"summary": rows, "runs": results},
                                                          indent=1))
    _plot(results, out / "algorithms.png")
    return rows


def _plot(results: list[dict[str, Any]], path: Path) -> None:
    tasks = list(dict.fromkeys(r["task"] for r in results))
    methods = list(dict.fromkeys(r["method"] for r in results))
    fig, axes = pyplot().subplots(1, len(tasks), figsize=(5.2 * len(tasks), 3.8), squeeze=False)
    for ax, task in zip(axes[0], tasks, strict=True):
        for k, method in enumerate(methods):
            mine = [r for r in results if r["task"] == task and r["method"] == method
                    and r["curve"]]
            if not mine:
                continue
            grid, mean = mean_curve([r["curve"] for r in mine])
            ax.plot(grid, mean, color=f"C{k}", lw=2, label=f"{method} ({len(mine)})")
        ax.axhline(LEVEL, color="gray", ls=":", lw=1)
        ax.set_xscale("log")
        ax.set_title(task)
        ax.set_xlabel("environment steps (log)")
        ax.set_ylabel("sample success (mean of seeds)")
        ax.set_ylim(-0.05, 1.05)
        ax.legend(fontsize=7)
    save_figure(fig, path)


def _baseline_final(result: dict[str, Any]) -> dict[str, Any]:
    """A baseline's final success: its evaluation, the protocol of GPS's final policy.

    A result from before that evaluation existed gives its last training window, and says so.
    """
    if "evaluation" in result:
        rates = [c["success_rate"] for c in result["evaluation"]["conditions"]]
        return {"final_policy": result["evaluation"]["policy"],
                "final_success": float(np.mean(rates))}
    return {"final_policy": "state MLP, last training window",
            "final_success": result["curve"][-1][1] if result["curve"] else None}


def _baseline_rows(done: Path, task: str, preset: str, reward: str, T: int
                   ) -> list[dict[str, Any]]:
    """Rows of every finished baseline in ``done`` with this preset and reward, at any budget.

    A results folder keeps the baselines of earlier calls (e.g. SAC at a smaller budget
    than PPO): each budget is its own row, named with it.
    """
    rows = []
    for path in sorted(done.glob("*.json")):
        result = json.loads(path.read_text())
        if (result.get("preset"), result.get("reward")) != (preset, reward):
            continue
        budget = int(path.stem.rsplit("-", 1)[1])
        reached = steps_to(result["curve"], LEVEL)
        setting = setting_label(result.get("hyperparameters"))
        rows.append({"method": f"{result['method']} ({preset}, {reward} reward, "
                               f"{budget // 1000}k steps{', ' + setting if setting else ''})",
                     "task": task, "seed": result["seed"], "curve": result["curve"],
                     "rollouts_to_level": None if reached is None else reached // T,
                     "rollouts": result["env_steps"] // T,
                     **_baseline_final(result),
                     "train_s": result["wall_s"]})
    rows.sort(key=lambda r: (r["method"], r["seed"]))
    return rows


def _prior(out: Path, task: str, algorithms: list[str], seed: int) -> str:
    """RLPD's prior data for ``seed``: the stage-1 rollouts of that seed's GPS run of ``task``.

    MDGPS's run if it is in the comparison, else the first algorithm's (the runs sharing a
    warm start share their stage 1).
    """
    algorithm = "mdgps" if "mdgps" in algorithms else algorithms[0]
    path = out / "runs" / task / f"{algorithm}-seed{seed}" / ROLLOUTS_FILE
    if not path.is_file():
        raise InputError(f"rlpd seed {seed} needs the GPS run of that seed ({path} is missing): "
                         "give it among --seeds")
    return str(path)


def _train_and_read(config: dict[str, Any], out: str, algorithm: str, task: str,
                    seed: int) -> dict[str, Any]:
    """A job: train (or resume, or find finished) one run, then read its row."""
    from pipelines.sweep.sweep import train_job

    train_job(config, out)
    return algorithm_result(Path(out), algorithm, task, seed)


def run_algorithms(tasks: list[str], algorithms: list[str], seeds: list[int], out: Path,
                   backend: Any, overrides: tuple[str, ...] = (),
                   baselines: tuple[str, ...] = (), multiplier: float = 20.0,
                   preset: str = "zoo", reward: str = "shaped",
                   baseline_seeds: list[int] | None = None, window: int = 5000,
                   baseline_steps: int | None = None,
                   hyperparameters: dict[str, Any] | None = None) -> list[dict[str, Any]]:
    """Train every (task, algorithm, seed) into ``out/runs/`` and write the comparison.

    Resumable: finished runs are read, unfinished ones resume their checkpoints, finished
    baselines are kept in ``out/baselines/``. Baselines train on ``tasks[0]`` for
    ``baseline_steps`` environment steps, or (None) ``multiplier`` times the most a GPS run
    of that task used, with the preset's settings updated by ``hyperparameters`` (see
    :func:`~pipelines.baselines.efficiency.baseline_job`).
    """
    from gps.utils.config import to_dict
    from pipelines.sweep.backends import Job
    from pipelines.visuomotor.config import load_run_config

    jobs = []
    for task in tasks:
        for algorithm in algorithms:
            for seed in seeds:
                config, _ = load_run_config(task, [*algorithm_overrides(algorithm),
                                                   *overrides], seed)
                run_dir = out / "runs" / Path(task).stem / f"{algorithm}-seed{seed}"
                jobs.append(Job(f"{Path(task).stem} {algorithm} seed {seed}", _train_and_read,
                                {"config": to_dict(config), "out": str(run_dir),
                                 "algorithm": algorithm, "task": Path(task).stem,
                                 "seed": seed}))
    results: list[dict[str, Any]] = list(backend.run(jobs, desc="GPS algorithms"))
    if baselines:
        first = Path(tasks[0]).stem
        budget = baseline_steps or int(multiplier * max(r["curve"][-1][0] for r in results
                                                        if r["task"] == first and r["curve"]))
        config, _ = load_run_config(tasks[0], list(overrides), 0)
        done = out / "baselines"
        run_baselines(backend, done, {
            baseline_name(b, s, budget, preset, reward, hyperparameters)[:-len(".json")]: {
                "algorithm": b, "run_config": to_dict(config.with_overrides(seed=s)),
                "budget": budget, "seed": s, "window": window, "preset": preset,
                "reward": reward, "hyperparameters": hyperparameters,
                "prior": _prior(out, first, algorithms, s) if b == "rlpd" else None}
            for b in baselines
            for s in (baseline_seeds if baseline_seeds is not None else seeds)})
        results += _baseline_rows(done, first, preset, reward, config.world.episode_steps)
    return write_algorithms(results, out)
