"""``gps sweep``: train every run of a sweep file, then run both experiments on the policies.

Every step is a job on a backend (:mod:`pipelines.sweep.backends`): one regressor
pretraining per distinct setting, one training job per run × seed, one generalisation job per
policy and one robustness job per policy × axis. Jobs get their inputs by value and return
their outputs by value; the driver writes everything into one sweep directory::

    OUT/runs/NAME-seedS/     each run's directory (policy.pt, metrics.jsonl, curves, ...)
    OUT/eval/*.json          each evaluation job's result, keyed by its parameters
    OUT/generalization.*     Table I (md, csv, png heat map, json with every trial)
    OUT/robustness_AXIS.*    Table II per axis, robustness.png, robustness.json
    OUT/sweep.json           wall time of every job and of the whole sweep

Resuming is running the same command again: finished runs and evaluations whose parameters
and policy are unchanged are skipped, and a run killed mid-training continues from its last
checkpoint (a training job writes its checkpoints where it runs: on a Ray cluster without a
shared file system a killed run restarts unless it lands on the same node).
"""

from __future__ import annotations

import dataclasses
import json
import time
from pathlib import Path
from typing import Any

import numpy as np

from envs.objects import expand_objects
from gps.utils.config import to_dict
from gps.utils.io import atomic_write_bytes, atomic_write_text
from gps.utils.keys import content_key
from pipelines.evaluation import (
    PlacementOverride,
    generalization_job,
    load_policy_ref,
    policy_label,
    robustness_job,
    write_generalization,
    write_robustness,
)
from pipelines.evaluation.statistics import seed_table
from pipelines.sweep.backends import Backend, Job
from pipelines.sweep.config import SweepConfig

__all__ = ["ARTIFACTS", "pretrain_job", "run_sweep", "train_job"]

ARTIFACTS = ("config.yaml", "metrics.jsonl", "policy.pt", "evaluation.json",
             "learning_curve.png")
"""The files of a finished run a training job sends back to the driver."""


def pretrain_job(config: dict[str, Any]) -> None:
    """Train and cache the distance regressor of one run config (a no-op when cached)."""
    from pipelines.visuomotor.config import run_config_from_dict
    from pipelines.visuomotor.train import pretrained_regressor

    pretrained_regressor(run_config_from_dict(config), progress=False)


def train_job(config: dict[str, Any], out: str, progress: bool = False) -> dict[str, Any]:
    """Train one run into ``out`` (resuming a checkpoint there); return its artifacts' bytes."""
    from pipelines.visuomotor.config import run_config_from_dict
    from pipelines.visuomotor.train import train

    run_dir = Path(out)
    start = time.perf_counter()
    if not (run_dir / "evaluation.json").exists():  # written last: the run's end marker
        train(run_config_from_dict(config, source=out), run_dir,
              resume=(run_dir / "config.yaml").exists(), progress=progress)
    return {"artifacts": {name: (run_dir / name).read_bytes() for name in ARTIFACTS
                          if (run_dir / name).exists()},
            "wall_s": time.perf_counter() - start}


def _suffix(ablate: str | None) -> str:
    return f" no-{ablate}" if ablate else ""


def _gather(run_dir: Path, artifacts: dict[str, bytes]) -> None:
    """Write a job's artifacts into the driver's run directory (skipping identical files)."""
    for name, data in artifacts.items():
        path = run_dir / name
        if not path.exists() or path.read_bytes() != data:
            atomic_write_bytes(path, data)


def run_sweep(config: SweepConfig, out: Path, backend: Backend) -> dict[str, Any]:
    """Run the sweep into ``out``; returns the summary written to ``out/sweep.json``."""
    from pipelines.visuomotor.config import load_run_config

    start = time.perf_counter()
    out.mkdir(parents=True, exist_ok=True)
    progress = backend.workers == 1 and type(backend).__name__ == "LocalBackend"
    runs: dict[str, Any] = {}
    for name in config.runs:
        for seed in config.seeds:
            run_config, path = load_run_config(name, list(config.set), seed)
            runs[f"{path.stem}-seed{seed}"] = (path.stem, run_config)
    summary: dict[str, Any] = {"runs": {}, "evaluations": {}}

    settings = {c.pretraining: c for _, c in runs.values() if c.policy.pretrained_conv}
    backend.run([Job(f"pretrain {i}", pretrain_job, {"config": to_dict(c)})
                 for i, c in enumerate(settings.values())], desc="pretraining")

    # longest runs (most conditions) first: they bound the sweep's wall time
    order = sorted(runs, key=lambda r: -len(runs[r][1].conditions()))
    jobs = [Job(r, train_job, {"config": to_dict(runs[r][1]), "out": str(out / "runs" / r),
                               "progress": progress}) for r in order]

    def trained(job: Job, result: dict[str, Any]) -> None:
        _gather(out / "runs" / job.name, result["artifacts"])
        summary["runs"][job.name] = {"train_job_s": round(result["wall_s"], 1)}

    backend.run(jobs, desc="training", on_result=trained)

    multi_seed = len(config.seeds) > 1
    refs = {}
    for r, (_, run_config) in runs.items():
        label = policy_label(run_config.objects)
        refs[r] = load_policy_ref(out / "runs" / r,
                                  f"{label} s{run_config.seed}" if multi_seed else label)
    threads = None if progress else 1
    eval_jobs: list[Job] = []
    if config.generalization is not None:
        g = config.generalization
        eval_jobs += [Job(f"{r}{_suffix(a)} generalization", generalization_job, {
            "ref": refs[r], "objects": expand_objects(g.objects), "trials": g.trials,
            "placement": g.placement(), "seed": runs[r][1].seed, "ablate": a})
            for a in (None, *g.ablations) for r in runs]
    if config.robustness is not None:
        rb = config.robustness
        chosen = [r for r in runs if rb.runs is None or runs[r][0] in rb.runs]
        eval_jobs += [Job(f"{r}{_suffix(a)} robustness {axis}", robustness_job, {
            "ref": refs[r], "objects": expand_objects(rb.objects), "axis": axis,
            "offsets": rb.axis_offsets(axis), "trials": rb.trials, "seed": runs[r][1].seed,
            "ablate": a})
            for axis in rb.axes for a in (None, *rb.ablations) for r in chosen]
    results = _run_cached(eval_jobs, out / "eval", backend, threads, progress, summary)
    if config.generalization is not None:
        generalization = [v for k, v in results.items() if k.endswith("generalization")]
        write_generalization(generalization, out)
        if multi_seed:
            _write_seed_table(generalization, runs, refs, out)
    if config.robustness is not None:
        write_robustness([v for k, v in results.items() if " robustness " in k], out)
    summary["wall_s"] = round(time.perf_counter() - start, 1)
    summary["backend"] = {"name": type(backend).__name__, "workers": backend.workers}
    atomic_write_text(out / "sweep.json", json.dumps(summary, indent=2))
    return summary


def _write_seed_table(results: list[dict[str, Any]], runs: dict[str, Any],
                      refs: dict[str, Any], out: Path) -> None:
    """``seeds.md``: each run's mean success over Table I's objects, over its seeds.

    One row per run (and ablation), with the 95 % bootstrap interval of the mean over seeds,
    the IQM from 5 seeds, and whether its interval lies apart from the best run's.
    """
    by_label = {refs[r].label: runs[r][0] for r in runs}
    groups: dict[str, list[float]] = {}
    for result in results:
        name = by_label[result["policy"]] + _suffix(result.get("ablate"))
        groups.setdefault(name, []).append(
            float(np.mean([c["success_rate"] for c in result["conditions"]])))
    atomic_write_text(out / "seeds.md", seed_table(
        groups, "Table I's mean success per run, over seeds"))


def _run_cached(jobs: list[Job], folder: Path, backend: Backend, threads: int | None,
                progress: bool, summary: dict[str, Any]) -> dict[str, Any]:
    """Run evaluation jobs whose cached result (same parameters, same policy) is missing."""
    folder.mkdir(parents=True, exist_ok=True)
    results: dict[str, Any] = {}
    todo = []
    for job in jobs:
        key = _job_key(job)
        path = folder / _cache_name(job)
        if path.exists():
            cached = json.loads(path.read_text())
            if cached.get("key") == key:
                results[job.name] = cached["result"]
                continue
        todo.append(Job(job.name, _timed, {"fn": job.fn, "kwargs": {
            **job.kwargs, "threads": threads, "progress": progress}}))

    def finished(job: Job, timed: tuple[dict[str, Any], float]) -> None:
        path = folder / _cache_name(job)
        key = _job_key(Job(job.name, job.kwargs["fn"], job.kwargs["kwargs"]))
        atomic_write_text(path, json.dumps({"key": key, "result": timed[0]}))
        summary["evaluations"][job.name] = {"eval_job_s": round(timed[1], 1)}

    backend.run(todo, desc="evaluation", on_result=finished)
    for job in jobs:
        if job.name not in results:
            path = folder / _cache_name(job)
            results[job.name] = json.loads(path.read_text())["result"]
    return {job.name: results[job.name] for job in jobs}


def _cache_name(job: Job) -> str:
    """File name of an evaluation job's cached result."""
    return f"{job.name.replace(' ', '_')}.json"


def _timed(fn: Any, kwargs: dict[str, Any]) -> tuple[Any, float]:
    """``fn(**kwargs)`` and the seconds it took (where it ran)."""
    start = time.perf_counter()
    return fn(**kwargs), time.perf_counter() - start


def _job_key(job: Job) -> str:
    """Hash of an evaluation job's parameters and its policy's bytes."""
    params = {k: dataclasses.asdict(v) if isinstance(v, PlacementOverride) else v
              for k, v in job.kwargs.items() if k not in ("ref", "threads", "progress")}
    ref = job.kwargs["ref"]
    return content_key({"params": params, "label": ref.label,
                        "policy": content_key(ref.data, length=64)}, length=64)
