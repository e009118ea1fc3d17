"""``gps regrasp``'s dispatch, and the subcommands that are one step each."""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

import numpy as np

from gps.utils.config import load_yaml
from gps_cli.regrasp.probe import probe
from gps_cli.regrasp.replicates import compare, replicate, replicate_teacher, spread
from gps_cli.regrasp.steps import (
    data_folder,
    distill_config,
    distilled,
    evaluate_into,
    report_line,
    train_config,
    train_teacher,
)
from regrasp.combined import load_combined, save_combined
from regrasp.config import RegraspConfig
from regrasp.data import GraspDataset, collect, first, load_dataset, stacked
from regrasp.mdgps import TEACHERS, mdgps, search_objects, search_table
from regrasp.predictor import (
    FeatureExtractor,
    fold_accuracy,
    fold_decisions,
    linear_svm,
    modality_features,
    verdict_counts,
)
from regrasp.train import load_curve, plot_curves

_ROWS = (("tactile", "Tactile (ST-HMP)"), ("fingers", "Finger angles"),
         ("wrench", "Force-torque"), ("orientation", "Hand orientation"),
         ("all", "All features"))


def run(args: argparse.Namespace) -> int:
    """Run the chosen subcommand; returns the exit status."""
    config = load_yaml(RegraspConfig, args.config)
    if args.action == "train":
        train_teacher(args.object, train_config(config, args.object, args.updates, args.seed),
                      data_folder(args.data, args.object), args.grasps, args.workers,
                      args.out)
        return 0
    if args.action == "distill":
        config = distill_config(args, config, args.seed)
        combined = distilled(args, config)
        save_combined(combined, args.out or args.policies / "combined.pt")
        print(report_line(combined))
        return 0
    if args.action == "eval":
        combined_path = None if args.individual_only else (args.combined or
                                                           args.policies / "combined.pt")
        print(evaluate_into(config, args.objects, args.policies, combined_path, args.out,
                            args.grasps, args.workers, args.seed, act=args.act,
                            fresh=args.fresh, individual=not args.combined_only,
                            need_individual=args.individual_only, judge=args.combined_judge))
        return 0
    if args.action == "replicate":
        return replicate(args, config)
    if args.action == "replicate-teacher":
        return replicate_teacher(args, config)
    if args.action == "compare":
        return compare(args)
    if args.action == "spread":
        return spread(args)
    if args.action == "curves":
        labels = args.labels or [str(p) for p in args.policies]
        if len(labels) != len(args.policies):
            raise SystemExit(f"--labels: {len(labels)} given for {len(args.policies)} folders")
        curves = {o: {lab: load_curve(folder / f"{o}.pt")
                      for lab, folder in zip(labels, args.policies, strict=True)
                      if (folder / f"{o}.pt").is_file()} for o in args.objects}
        plot_curves(curves, args.out)
        print(f"wrote {args.out}")
        return 0
    if args.action == "probe":
        return probe(args, config)
    if args.action == "search":
        return _search(args, config)
    if args.action == "mdgps":
        return _mdgps(args, config)
    if args.action == "collect":
        out = data_folder(args.out, args.object)
        collect(config.episode_for(args.object), args.grasps, out, seed=args.seed,
                chunk_size=args.chunk_size, workers=args.workers)
        data = load_dataset(out)
        print(f"{out}: {len(data.success)} grasps, success {100 * data.success.mean():.1f} %, "
              f"lifted {100 * data.lifted.mean():.1f} %")
        return 0
    return _predictor(args, config)


def _predictor(args: argparse.Namespace, config: RegraspConfig) -> int:
    """``gps regrasp predictor --data DIR...``: seed 001 Table I and the verdicts' errors.

    Several ``--data`` folders are stacked into one data set, as the general predictor's
    (the first n grasps of each at size n), and the folds are stratified by data set and
    outcome. The verdict table breaks the tactile predictor's out-of-fold errors down by data
    set, and a ``--held-out`` set is judged by the predictor fitted on every grasp.
    """
    sets = _named_datasets(args.data, "--data")
    held_out = _named_datasets(args.held_out, "--held-out")
    both = sorted(set(sets) & set(held_out))
    if both:
        raise SystemExit(f"--held-out: {both[0]!r} is in --data too; a held-out set is one the "
                         "predictor was not fitted on")
    largest = max(len(d.success) for d in sets.values())
    sizes = sorted({min(n, largest) for n in args.sizes})
    results: dict[int, dict[str, float]] = {}
    totals: dict[int, int] = {}
    for n in sizes:
        parts = {name: first(d, n) for name, d in sets.items()}
        subset = stacked(list(parts.values()))
        origin = np.concatenate([np.full(len(d.success), i) for i, d in enumerate(parts.values())])
        strata = origin * 2 + subset.success if len(parts) > 1 else None
        extractor = FeatureExtractor.fit(subset, config.features, seed=config.seed)
        feats = modality_features(extractor, subset)
        decisions = {m: fold_decisions(feats[m], subset.success, seed=config.seed,
                                       strata=strata, C=args.svm_c) for m, _ in _ROWS}
        results[n] = {m: fold_accuracy(d > 0, tests, subset.success)
                      for m, (d, tests) in decisions.items()}
        totals[n] = len(subset.success)
    # from here on the largest size's (the loop's last): its tactile predictor's verdicts, out
    # of fold per data set, and fitted on every grasp for the held-out sets
    verdicts = decisions["tactile"][0]
    if args.save:
        extractor.save(args.save)
    rows = {name: (verdicts[origin == i], d.success)
            for i, (name, d) in enumerate(parts.items())}
    if held_out:
        svm = linear_svm(args.svm_c, config.seed).fit(feats["tactile"], subset.success)
        rows.update({f"{name} (held out)": (svm.decision_function(
            extractor.features(d, "tactile")), d.success) for name, d in held_out.items()})
    print(f"success rate of the data set: {100 * subset.success.mean():.1f} % of "
          f"{totals[sizes[-1]]} grasps" + (f" ({', '.join(sets)})" if len(sets) > 1 else ""))
    print("| Features | " + " | ".join(f"{totals[n]} grasps, acc. %" for n in sizes) + " |")
    print("|---|" + "---|" * len(sizes))
    for key, label in _ROWS:
        print(f"| {label} | " + " | ".join(f"{100 * results[n][key]:.1f}" for n in sizes) + " |")
    print(f"\nTactile verdicts at {totals[sizes[-1]]} grasps (out of fold; held-out sets: fitted "
          "on all), stable where the SVM's decision value exceeds the margin (0: the SVM's "
          "own). A failed grasp called stable is lost to any regrasp policy.\n")
    print("| data set | margin | grasps | acc. % | failed | failed called stable | held called "
          "unstable |\n|---|---|---|---|---|---|---|")
    for name, (decision, held) in rows.items():
        for margin in args.margins:
            predicted = decision > margin
            failed, stable, unstable = verdict_counts(predicted, held)
            print(f"| {name} | {margin:g} | {len(held)} | {100 * np.mean(predicted == held):.1f} "
                  f"| {failed} | {stable} | {unstable} |")
    return 0


def _named_datasets(folders: list[Path], flag: str) -> dict[str, GraspDataset]:
    """The data sets of ``folders`` by folder name; two of one name are refused."""
    names = [Path(f).name for f in folders]
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise SystemExit(f"{flag}: two folders named {twice[0]!r}; each data set is shown by "
                         "its folder's name")
    return {name: load_dataset(f) for name, f in zip(names, folders, strict=True)}


def _search(args: argparse.Namespace, config: RegraspConfig) -> int:
    """Search every training object's failed transfer grasps; print what the search found."""
    cfg = config.distill
    names = args.objects or list(cfg.training_objects)
    unknown = sorted(set(names) - set(cfg.training_objects))
    if unknown:
        raise SystemExit(f"--objects: {unknown} are not in distill.training_objects "
                         f"{list(cfg.training_objects)}")
    if args.search_data is None and len(cfg.search_data) != 1:
        raise SystemExit(f"distill.search_data names {list(cfg.search_data)}; name the folder "
                         "to search into with --search-data")
    folder = args.data_root / (args.search_data or cfg.search_data[0])
    prior = load_combined(args.prior, config) if args.prior else None
    try:
        rows = search_objects(config, names, args.policies, args.data_root, folder, prior,
                              f"combined:{args.prior}" if prior else TEACHERS, args.workers)
    except (FileNotFoundError, ValueError) as err:
        raise SystemExit(str(err)) from None
    print(search_table(rows, iterations=False))
    return 0


def _mdgps(args: argparse.Namespace, config: RegraspConfig) -> int:
    """``gps regrasp mdgps``: search and distil ``mdgps.iterations`` times; the summary."""
    if args.iterations is not None:
        try:
            config = dataclasses.replace(config, mdgps=dataclasses.replace(
                config.mdgps, iterations=args.iterations))
        except ValueError as err:
            raise SystemExit(f"--iterations: {err}") from None
    try:
        rows = mdgps(config, args.policies, args.data_root, args.out, args.workers)
    except (FileNotFoundError, ValueError) as err:
        raise SystemExit(str(err)) from None
    n = config.mdgps.iterations
    print(search_table(rows))
    print(f"\nthe last row per object is student {n}'s own correction, tried once per grasp; "
          f"wrote {args.out / 'summary.md'}, {args.out / 'summary.png'}\nevaluate it: gps "
          f"regrasp eval --combined-only --combined {args.out / f'iter-{n}' / 'combined.pt'} "
          f"--out {args.out / 'eval'}")
    return 0
