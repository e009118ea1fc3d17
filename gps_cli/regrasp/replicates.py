"""Replicated and paired evaluations.

``gps regrasp replicate``, ``replicate-teacher``, ``spread`` and ``compare``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from gps.utils.io import atomic_write_bytes, atomic_write_text
from gps_cli.regrasp.steps import (
    data_folder,
    distill_config,
    distilled,
    evaluate_into,
    report_line,
    require_rows,
    train_config,
    train_teacher,
)
from regrasp.combined import save_combined
from regrasp.config import RegraspConfig
from regrasp.evaluate import (
    comparison_table,
    paired_comparison,
    pooled_outcomes,
    read_outcomes,
    table_order,
    verdict_errors,
)
from regrasp.replicates import paired_plot, replicate_plot, replicate_summary, replicate_table
from regrasp.train import load_curve, trained_mismatch


def replicate(args: argparse.Namespace, config: RegraspConfig) -> int:
    """``gps regrasp replicate --seeds ...``: distil per seed, evaluate, and the spread."""
    labels = _replicate_labels(args)
    distill_config(args, config, None)  # bad distillation flags exit before any work
    evals = []
    for seed in args.seeds:
        folder = args.out / f"seed-{seed}"
        if (folder / "combined.pt").is_file():  # its report has timings: keep its bytes
            print(f"seed {seed}: kept {folder / 'combined.pt'}")
        else:
            combined = distilled(args, distill_config(args, config, seed))
            save_combined(combined, folder / "combined.pt")
            print(f"seed {seed}: {report_line(combined)}", flush=True)
        evaluate_into(config, args.objects, args.policies, folder / "combined.pt",
                      folder / "eval", args.grasps, args.workers, args.eval_seed,
                      individual=False, judge=args.combined_judge)
        evals.append(folder / "eval")
    return _replicate_report(args, labels, evals, ("combined_1",))


def replicate_teacher(args: argparse.Namespace, config: RegraspConfig) -> int:
    """``gps regrasp replicate-teacher --object NAME --seeds ...``: the spread over draws.

    Each seed trains the teacher as ``train --seed S`` does, on one data set, and is evaluated
    as ``eval --individual-only`` with the run's config (the draws differ by training alone,
    and each evaluates the same grasps as that command).
    """
    labels = _replicate_labels(args)
    data = data_folder(args.data, args.object)
    if not any(data.glob("chunk-*.npz")):  # one data set for every draw, not one per seed
        raise SystemExit(f"--data: no data set in {data}; collect it first (gps regrasp "
                         f"collect --object {args.object} --out {data})")
    sources = _continued_searches(args, config)
    evals = []
    for seed in args.seeds:
        folder, run = args.out / f"seed-{seed}", train_config(config, args.object,
                                                               args.updates, seed)
        path = folder / f"{args.object}.pt"
        if path.is_file():
            mismatch = trained_mismatch(path, run)
            if mismatch:
                raise SystemExit(f"{path} was trained with {mismatch}: give this config "
                                 "another --out")
            print(f"seed {seed}: kept {path}")
        else:
            checkpoint = folder / f"{args.object}.reps.pt"
            if seed in sources and not checkpoint.is_file():  # a killed run goes on from its own
                atomic_write_bytes(checkpoint, sources[seed].read_bytes())
                print(f"seed {seed}: continuing {sources[seed]}", flush=True)
            print(f"seed {seed}: training", flush=True)
            train_teacher(args.object, run, data, 0, args.workers, folder)
        evaluate_into(config, [args.object], folder, None, folder / "eval", args.grasps,
                      args.workers, args.eval_seed, act=args.act, need_individual=True)
        evals.append(folder / "eval")
    return _replicate_report(args, labels, evals, ("after_1", "after_2", "after_3"))


def _continued_searches(args: argparse.Namespace, config: RegraspConfig) -> dict[int, Path]:
    """The REPS checkpoint ``--from`` gives each seed that OUT has not trained yet.

    Each is a finished search of the same config and seed with fewer updates, so the run
    goes on from it (as a search with more updates resumes) and gives what a training of the
    run's updates from scratch gives, without spending the updates again. Refused by name,
    before anything is written: a seed FROM lacks, one that holds the run's updates or more,
    and one trained with other ``reps`` values or another seed.
    """
    if args.from_dir is None:
        return {}
    sources = {}
    for seed in args.seeds:
        if (args.out / f"seed-{seed}" / f"{args.object}.pt").is_file():
            continue
        trained = args.from_dir / f"seed-{seed}" / f"{args.object}.pt"
        checkpoint = trained.with_name(f"{args.object}.reps.pt")
        if not (trained.is_file() and checkpoint.is_file()):
            raise SystemExit(f"--from: {trained.parent} holds no finished {args.object} "
                             f"search ({trained.name} and {checkpoint.name})")
        done = len(load_curve(trained)[0])
        wanted = train_config(config, args.object, args.updates, seed).reps_for(
            args.object).updates
        if done >= wanted:
            raise SystemExit(f"--from: {trained} holds {done} REPS updates and the run "
                             f"{wanted}: give --updates more than {done}")
        mismatch = trained_mismatch(trained, train_config(config, args.object, done, seed))
        if mismatch:
            raise SystemExit(f"--from: {trained} was trained with {mismatch}: it is another "
                             "config's search")
        sources[seed] = checkpoint
    return sources


def _replicate_labels(args: argparse.Namespace) -> list[str]:
    """The replicates' and ``--vs``'s labels; bad ``--seeds``, ``--labels``, ``--vs`` exit."""
    if len(set(args.seeds)) != len(args.seeds):
        raise SystemExit(f"--seeds: {args.seeds} repeat a seed; give each once")
    labels = args.labels or [args.out.name, "vs"][:1 + bool(args.vs)]
    if len(labels) != 1 + bool(args.vs) or len(set(labels)) != len(labels):
        raise SystemExit(f"--labels: {labels}: give {1 + bool(args.vs)} different labels")
    require_rows(args.vs or [], "--vs: ")
    return labels


def _replicate_report(args: argparse.Namespace, labels: list[str], evals: list[Path],
                      columns: tuple[str, ...]) -> int:
    """The spread of ``columns`` over ``evals`` (and ``--vs``): printed, ``OUT/spread.md``."""
    groups = dict(zip(labels, [evals, args.vs] if args.vs else [evals], strict=True))
    rows = [r for r in replicate_summary(groups) if r.column in columns]
    table = replicate_table(rows)
    atomic_write_text(args.out / "spread.md", table + "\n")
    print(table)
    if args.plot:
        print(f"wrote {replicate_plot(rows, args.plot)}")
    return 0


def spread(args: argparse.Namespace) -> int:
    """``gps regrasp spread EVAL... [--vs EVAL...]...``: replicates summarised per cell."""
    sets = [args.evals, *(args.vs or [])]
    labels = args.labels or [chr(ord("A") + i) for i in range(len(sets))]
    if len(labels) != len(sets):
        raise SystemExit(f"--labels: {len(labels)} given for {len(sets)} sets of evaluations")
    if len(set(labels)) != len(labels):
        raise SystemExit(f"--labels: {labels} name the same set twice; give each its own")
    require_rows([f for s in sets for f in s])
    rows = [r for r in replicate_summary(dict(zip(labels, sets, strict=True)))
            if r.column in args.columns]
    if not rows:
        raise SystemExit("the sets share no object whose columns every evaluation holds")
    print(replicate_table(rows))
    if args.plot:
        print(f"wrote {replicate_plot(rows, args.plot)}")
    return 0


def compare(args: argparse.Namespace) -> int:
    """``gps regrasp compare A B`` (or ``A1 A2 ... --vs B1 B2 ...``, pooled): McNemar per object."""
    if args.vs is None:
        if len(args.evals) != 2:
            raise SystemExit(f"compare: two EVAL folders, or several with --vs; got "
                             f"{len(args.evals)}")
        a, b = [args.evals[0]], [args.evals[1]]
    else:
        a, b = list(args.evals), list(args.vs)
        if len(a) != len(b):
            raise SystemExit(f"--vs: {len(b)} folders for {len(a)}; each EVAL is paired with "
                             "the --vs folder in its place, on the same grasps")

    def objects(folder: Path) -> set[str]:
        return {f.stem for f in (folder / "grasps").glob("*.csv")}

    names = args.objects or table_order(set.intersection(*map(objects, a + b)))
    if not names:
        raise SystemExit(f"{' '.join(map(str, a + b))} hold no per-grasp outcomes of a common "
                         "object (`grasps/NAME.csv`, written by `gps regrasp eval`)")
    pair = tuple(args.columns) if args.columns else None
    rates: dict[tuple[str, str], list[tuple[float, float]]] = {}  # every pair's, for --plot
    try:
        outcomes = {}
        for n in names:
            xs, ys = [read_outcomes(f, n) for f in a], [read_outcomes(f, n) for f in b]
            for x, y, fa, fb in zip(xs, ys, a, b, strict=True):
                if not np.array_equal(x.offsets, y.offsets):
                    raise ValueError(f"{fa} and {fb} hold different grasps of {n}: run each "
                                     "pair with the same --seed and --grasps")
                if args.plot:
                    for r in paired_comparison(x, y, pair):
                        rates.setdefault((n, str(r["column"])), []).append(
                            (float(r["a"]), float(r["b"])))
            outcomes[n] = (pooled_outcomes(xs), pooled_outcomes(ys))
        comparisons = {n: paired_comparison(x, y, pair) for n, (x, y) in outcomes.items()}
    except (FileNotFoundError, ValueError) as err:
        raise SystemExit(str(err)) from None
    labels = tuple(args.labels) if args.labels else (_folders_label(a), _folders_label(b))
    if len(a) > 1:
        print(f"{len(a)} pairs of evaluations pooled, grasp by grasp: "
              + ", ".join(f"{n} {len(x.offsets)} grasps" for n, (x, _) in outcomes.items())
              + "\n")
    print(comparison_table(comparisons, (labels[0], labels[1])))
    print(f"\n| object | failed first grasps | called stable but failed: {labels[0]} / "
          f"{labels[1]} | called unstable but held: {labels[0]} / {labels[1]} |\n"
          "|---|---|---|---|")
    for n, (x, y) in outcomes.items():
        (failed, stable_x, unstable_x), (_, stable_y, unstable_y) = (verdict_errors(x),
                                                                   verdict_errors(y))
        print(f"| {n} | {failed} | {stable_x} / {stable_y} | {unstable_x} / {unstable_y} |")
    if args.plot:
        pooled = {(n, str(r["column"])): (float(r["a"]), float(r["b"]))
                  for n, rows in comparisons.items() for r in rows}
        print(f"wrote {paired_plot(rates, pooled, (labels[0], labels[1]), args.plot)}")
    return 0


def _folders_label(folders: list[Path]) -> str:
    """A table label for one folder or several pooled: the first's path (and how many more)."""
    return str(folders[0]) + (f" (+{len(folders) - 1})" if len(folders) > 1 else "")
