"""``gps regrasp``: collect grasp data, evaluate the stability predictor (seed 001 Table I).

Subcommands:
    collect    random grasps of one object into a chunked, resumable data set folder
    predictor  5-fold CV accuracy of the ST-HMP + linear SVM predictor per modality
    train      an object's grasp model and REPS regrasp policy, with its learning curve
    search     per failed grasp, a local search around its teacher (GPS's local policies)
    mdgps      search and distil in turn, each search around the last student (MDGPS)
    distill    the combined network from the trained policies (Adam via TorchPolicyOpt, LM)
    eval       seed 000 Table 1: success after 0-3 regrasps and after 1 combined regrasp
    compare    two evaluations of the same grasps, grasp by grasp (McNemar's exact test)
    spread     Table 1's cells over replicated evaluations, two sets by Welch's t-test
    replicate  distil with several seeds, evaluate each combined policy, and their spread
    replicate-teacher  train one teacher with several seeds, evaluate each, and their spread
    probe      how much of the grasp error the features carry (linear and nonlinear ceilings)
    curves     learning curves of several policy folders in one PNG
"""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

import numpy as np
from tqdm import tqdm

from envs.regrasp_world import RegraspWorld, compose_adjustment
from gps.utils.config import load_yaml
from gps.utils.io import atomic_write_text
from regrasp.combined import CombinedPolicy, distill, load_combined, save_combined
from regrasp.config import ADJUSTMENT_AXES, TARGETS, RegraspConfig
from regrasp.data import GraspDataset, collect, first, load_dataset, stacked
from regrasp.evaluate import (
    ACTS,
    comparison_table,
    evaluate_object,
    evaluation_key,
    kept_outcomes,
    markdown_table,
    paired_comparison,
    pooled_outcomes,
    read_outcomes,
    read_rows,
    table_order,
    table_row,
    verdict_errors,
    write_outcomes,
    write_row,
)
from regrasp.mdgps import TEACHERS, mdgps, search_objects, search_table
from regrasp.model import GraspModel
from regrasp.predictor import (
    MODALITIES,
    FeatureExtractor,
    fold_accuracy,
    fold_decisions,
    linear_svm,
    modality_features,
    pooled,
    verdict_counts,
)
from regrasp.probe import (
    ORACLE_SUBSETS,
    error_r2,
    least_squares_policy,
    nonlinear_readout,
    partial_undo,
    r2_score,
)
from regrasp.replicates import (
    RATE_COLUMNS,
    paired_plot,
    replicate_plot,
    replicate_summary,
    replicate_table,
)
from regrasp.runner import GraspRunner
from regrasp.train import (
    fitted_model,
    load_curve,
    load_trained,
    plot_curve,
    plot_curves,
    save_trained,
    train_object,
)

__all__ = ["add_arguments", "run"]

_DEFAULT_CONFIG = Path(__file__).resolve().parent.parent / "configs" / "regrasp.yaml"
_POLICIES = Path("runs/regrasp/policies")
JUDGES = ("general", "own")
_JUDGE_HELP = ("which predictor decides the grasps the combined policy regrasps: the general "
               "one (the combined policy's, the shipped table's) or the object's own "
               "(POLICIES/NAME.pt's, as the individual columns; the general one where there "
               "is none): the combined and individual columns then differ by policy alone")
_ROWS = (("tactile", "Tactile (ST-HMP)"), ("fingers", "Finger angles"),
         ("wrench", "Force-torque"), ("orientation", "Hand orientation"),
         ("all", "All features"))


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Register the subcommands and their options."""
    parser.add_argument("--config", type=Path, default=_DEFAULT_CONFIG, help="run config YAML")
    sub = parser.add_subparsers(dest="action", required=True)
    c = sub.add_parser("collect", help="collect random grasps of one object")
    c.add_argument("--object", required=True, choices=("cylinder", "box", "ball", "novel"))
    c.add_argument("--grasps", type=int, required=True)
    c.add_argument("--out", type=Path, default=None, help="folder (default runs/regrasp/OBJECT)")
    c.add_argument("--seed", type=int, default=0)
    c.add_argument("--workers", type=int, default=1, help="simulator processes")
    c.add_argument("--chunk-size", type=int, default=25)
    pr = sub.add_parser("predictor", help="seed 001 Table I: CV accuracy per modality")
    pr.add_argument("--data", type=Path, nargs="+", required=True,
                    help="collected data set folders; several are stacked into one, as the "
                         "general predictor's")
    pr.add_argument("--held-out", type=Path, nargs="+", default=[],
                    help="data sets judged by the predictor fitted on every --data grasp (a "
                         "new object, e.g. the novel one)")
    pr.add_argument("--svm-c", type=_positive_float, default=1.0,
                    help="the linear SVM's C (the seed's: 1)")
    pr.add_argument("--margins", type=float, nargs="+", default=[0.0],
                    help="decision values above which the verdict table calls a grasp "
                         "stable, a row each (0: the SVM's own boundary): the trade between "
                         "failed grasps passed and held ones regrasped")
    pr.add_argument("--sizes", type=int, nargs="+", default=[500, 1000],
                    help="numbers of grasps to evaluate, the first N of each data set "
                         "(capped at what was collected)")
    pr.add_argument("--save", type=Path, default=None,
                    help="write the dictionary and z-scoring (.npz) learned on all grasps")
    t = sub.add_parser("train", help="an object's regrasp policy with REPS (seed 001 §V-B)")
    t.add_argument("--object", required=True, choices=("cylinder", "box", "ball", "novel"))
    t.add_argument("--data", type=Path, default=None, help="data set (default runs/regrasp/OBJECT)")
    t.add_argument("--grasps", type=int, default=300, help="grasps to collect if it is empty")
    t.add_argument("--updates", type=int, default=None, help="REPS updates (default: config)")
    t.add_argument("--seed", type=int, default=None,
                   help="training seed (default: config seed): the grasp model's dictionary, "
                        "SVM and PCA, REPS's grasps and draws, and a data set collected here; "
                        "another seed is a replicate of the teacher, give it its own --out")
    t.add_argument("--workers", type=int, default=1, help="simulator processes")
    t.add_argument("--out", type=Path, default=_POLICIES)
    se = sub.add_parser("search", help="per failed transfer grasp, a local search around its "
                        "prior correction, paid by the REPS reward (distill --targets search)")
    se.add_argument("--policies", type=Path, default=_POLICIES)
    se.add_argument("--data-root", type=Path, default=Path("runs/regrasp"))
    se.add_argument("--objects", nargs="+", default=None,
                    help="training objects to search (default: config distill.training_objects)")
    se.add_argument("--prior", type=Path, default=None,
                    help="a combined policy file whose corrections are the priors (MDGPS's "
                         "step around the global policy); default: each object's teacher")
    se.add_argument("--search-data", default=None,
                    help="result folder under DATA_ROOT (default: config distill.search_data "
                         "when it names one)")
    se.add_argument("--workers", type=int, default=1, help="simulator processes")
    md = sub.add_parser("mdgps", help="MDGPS: search around the teachers, distil, search around "
                        "the student, distil, ... (mdgps.iterations times)")
    md.add_argument("--policies", type=Path, default=_POLICIES, help="the teachers' folder")
    md.add_argument("--data-root", type=Path, default=Path("runs/regrasp"))
    md.add_argument("--iterations", type=int, default=None,
                    help="search-and-distil iterations (default: config mdgps.iterations); a "
                         "rerun with more extends the run in --out")
    md.add_argument("--out", type=Path, default=Path("runs/regrasp/mdgps"),
                    help="the run's folder: searches, students, summary.md / .png")
    md.add_argument("--workers", type=int, default=1, help="simulator processes")
    d = sub.add_parser("distill", help="the combined policy from the trained linear ones")
    _distill_arguments(d)
    d.add_argument("--out", type=Path, default=None,
                   help="combined policy file (default POLICIES/combined.pt)")
    d.add_argument("--seed", type=int, default=None,
                   help="seed of the split and the network's initial weights, nothing else "
                        "(default: config distill.seed, else the run's seed); several seeds "
                        "measure the spread over distillations of one teacher set (`gps "
                        "regrasp replicate`)")
    e = sub.add_parser("eval", help="seed 000 Table 1 (markdown + CSV)")
    e.add_argument("--objects", nargs="+", default=["cylinder", "box", "ball", "novel"])
    e.add_argument("--grasps", type=int, default=100, help="random grasps per object")
    e.add_argument("--workers", type=int, default=1, help="simulator processes")
    e.add_argument("--policies", type=Path, default=_POLICIES)
    e.add_argument("--combined", type=Path, default=None,
                   help="combined policy file (default POLICIES/combined.pt)")
    only = e.add_mutually_exclusive_group()
    only.add_argument("--combined-only", action="store_true",
                      help="only the combined column (to compare distillations on the same "
                           "grasps; predictor acc. is then the general predictor's)")
    only.add_argument("--individual-only", action="store_true",
                      help="only the individual policies' columns, no combined policy read "
                           "(to evaluate a teacher before distilling; the same grasps and "
                           "outcomes as with the combined column)")
    e.add_argument("--seed", type=int, default=1,
                   help="seed of the random grasps and policy samples (the shipped table: 1); "
                        "another seed is an independent replicate: give it its own --out")
    e.add_argument("--act", choices=ACTS, default="sample",
                   help="how the individual policies act: a sampled adjustment per regrasp "
                        "(the seed's, the shipped table's) or their mean map, deterministic "
                        "like the combined policy; give it its own --out")
    e.add_argument("--out", type=Path, default=Path("runs/regrasp/eval"),
                   help="one CSV per object; the table covers every CSV there. An object "
                        "already evaluated there with the same policy files, config, "
                        "--grasps, --seed and --act is read back, not simulated again "
                        "(a killed evaluation resumes)")
    e.add_argument("--combined-judge", choices=JUDGES, default="general",
                   help=_JUDGE_HELP)
    e.add_argument("--fresh", action="store_true",
                   help="simulate every object, even one kept under the same key (after "
                        "changing the simulator's code)")
    rp = sub.add_parser("replicate", help="distil with each of several seeds and evaluate "
                        "each combined policy on the same grasps: the spread over "
                        "distillations of one teacher set")
    _distill_arguments(rp)
    rp.add_argument("--seeds", type=int, nargs="+", required=True,
                    help="distillation seeds (the split and the initial weights)")
    rp.add_argument("--objects", nargs="+", default=["cylinder", "box", "ball", "novel"])
    rp.add_argument("--combined-judge", choices=JUDGES, default="general",
                    help=_JUDGE_HELP)
    rp.add_argument("--out", type=Path, required=True,
                    help="folder: OUT/seed-N/combined.pt and OUT/seed-N/eval per seed; a "
                         "rerun resumes: a seed's combined.pt is kept and its evaluated "
                         "objects are read back (delete OUT, or use another, after changing "
                         "the teachers)")
    _replicate_arguments(rp)
    rt = sub.add_parser("replicate-teacher", help="train one object's teacher with each of "
                        "several seeds (train --seed) and evaluate each on the same grasps: "
                        "the spread over training draws of one config")
    rt.add_argument("--object", required=True, choices=("cylinder", "box", "ball", "novel"))
    rt.add_argument("--data", type=Path, default=None,
                    help="collected data set, every draw's (default runs/regrasp/OBJECT)")
    rt.add_argument("--updates", type=int, default=None, help="REPS updates (default: config)")
    rt.add_argument("--seeds", type=int, nargs="+", required=True,
                    help="training seeds: the grasp model's dictionary, SVM and PCA, REPS's "
                         "grasps and draws")
    rt.add_argument("--act", choices=ACTS, default="sample",
                    help="how the policies act in the evaluation (as `eval --act`)")
    rt.add_argument("--out", type=Path, required=True,
                    help="folder: OUT/seed-N/OBJECT.pt (with its curve) and OUT/seed-N/eval "
                         "per seed; a rerun resumes: a trained seed is kept, a killed "
                         "training goes on from its REPS checkpoint, and evaluated seeds are "
                         "read back (use another OUT after changing the config)")
    _replicate_arguments(rt)
    co = sub.add_parser("compare", help="two evaluations of the same grasps, grasp by grasp "
                        "(McNemar's exact test per Table 1 column)")
    co.add_argument("evals", type=Path, nargs="+", metavar="EVAL",
                    help="two `eval --out` folders, run with the same --seed and --grasps; "
                         "or, with --vs, several (e.g. one per eval --seed)")
    co.add_argument("--vs", type=Path, nargs="+", default=None, metavar="EVAL",
                    help="as many folders as EVAL, each on its EVAL's grasps: every pair's "
                         "grasps are pooled into one test (more grasps, smaller gaps told)")
    co.add_argument("--objects", nargs="+", default=None,
                    help="objects to compare (default: every one all the folders hold)")
    co.add_argument("--labels", nargs=2, default=None,
                    help="a label for EVAL's side and one for the other")
    co.add_argument("--columns", nargs=2, default=None, choices=RATE_COLUMNS,
                    metavar=("COL_A", "COL_B"),
                    help="compare the first folder's COL_A with the second's COL_B, e.g. "
                         "after_1 combined_1: an individual policy against a combined one "
                         "(default: each column with itself)")
    co.add_argument("--plot", type=Path, default=None, metavar="PNG",
                    help="a panel per object and column: each pair's two rates joined by a "
                         "line, and the pooled ones")
    sp = sub.add_parser("spread", help="Table 1's cells over replicated evaluations (e.g. "
                        "distillation seeds), and two sets compared (Welch's t-test)")
    sp.add_argument("evals", type=Path, nargs="+", metavar="EVAL",
                    help="`eval --out` folders, one per replicate, best on the same grasps "
                         "(the same --seed and --grasps), so that only the policies differ")
    sp.add_argument("--vs", type=Path, nargs="+", default=None, metavar="EVAL",
                    help="a second set's folders: the table adds its mean minus the first's "
                         "and Welch's two-sided p over the replicates")
    sp.add_argument("--labels", nargs="+", default=None, help="a label per set")
    sp.add_argument("--columns", nargs="+", default=list(RATE_COLUMNS), choices=RATE_COLUMNS,
                    help="the Table 1 columns to summarise (default: every rate column)")
    sp.add_argument("--plot", type=Path, default=None, metavar="PNG",
                    help="also every replicate's rate as dots, a panel per column")
    cu = sub.add_parser("curves", help="learning curves of policy folders side by side")
    cu.add_argument("--policies", type=Path, nargs="+", required=True,
                    help="folders of trained policies; one line each")
    cu.add_argument("--labels", nargs="+", default=None, help="a label per folder")
    cu.add_argument("--objects", nargs="+", default=["cylinder", "box", "ball"])
    cu.add_argument("--out", type=Path, default=Path("runs/regrasp/curves.png"))
    q = sub.add_parser("probe", help="R² of the grasp error from the PCA features, and the "
                       "least-squares linear policy in the simulator")
    q.add_argument("--object", required=True, choices=("cylinder", "box", "ball", "novel"))
    q.add_argument("--data", type=Path, default=None, help="data set (default runs/regrasp/OBJECT)")
    q.add_argument("--components", type=int, nargs="*", default=[5, 10, 20],
                   help="feature counts of the R² table (none: no table)")
    q.add_argument("--simulate", type=int, default=0, metavar="N",
                   help="regrasp N failed grasps with the least-squares policy (reps.components "
                        "inputs), always shaken")
    q.add_argument("--oracle", type=int, default=0, metavar="N",
                   help="regrasp N failed grasps undoing their exact error, in parts (which "
                        "errors fail grasps), always shaken")
    q.add_argument("--ceiling", type=int, default=0, metavar="N",
                   help="regrasp N failed grasps with their error read out of fold by boosted "
                        "trees: from the 20 PCA features, then with --with's modalities too")
    q.add_argument("--with", dest="with_modalities", nargs="*", default=["fingers", "wrench"],
                   choices=MODALITIES[1:], help="modalities beside the tactile features in "
                   "--ceiling's second row (default: fingers wrench)")
    q.add_argument("--policies", type=Path, nargs="+", default=[], metavar="FILE",
                   help="trained policy files (`train`'s OBJECT.pt): the R² of each mean map's "
                        "adjustment against the failed grasps' exact undo, beside the "
                        "least-squares map's in sample, and its final exploration std")
    q.add_argument("--start", type=int, default=0, metavar="N",
                   help="of the data set's first N grasps, how many start with a finger inside "
                        "the object (episode.approach_clearance says where the arm starts)")
    q.add_argument("--workers", type=int, default=1, help="simulator processes")


def _distill_arguments(p: argparse.ArgumentParser) -> None:
    """The options of what a distillation fits (``distill`` and ``replicate`` share them)."""
    p.add_argument("--policies", type=Path, default=_POLICIES)
    p.add_argument("--data-root", type=Path, default=Path("runs/regrasp"))
    p.add_argument("--targets", choices=TARGETS, default=None,
                   help="what the network is fitted to (default: config distill.targets); "
                        "undo: the exact undo of each grasp's error, a privileged teacher; "
                        "mixed: the undo's --undo components, the teachers' others; "
                        "search: the results of `gps regrasp search`")
    p.add_argument("--search-data", nargs="+", default=None,
                   help="with --targets search: the folders under DATA_ROOT; several (searches "
                        "of the same grasps) are fitted as one, centred on the first's prior "
                        "(default: config distill.search_data)")
    p.add_argument("--centre", type=Path, default=None,
                   help="with --targets search: a combined policy file; of each grasp's tries "
                        "paid best, fit the one nearest its correction (default: config "
                        "distill.search_centre; none: nearest the search's prior)")
    p.add_argument("--ensemble", type=int, default=None, metavar="K",
                   help="average K distillations (seeds SEED, SEED+1, ...) into one network "
                        "of 20*K tanh units (default: config distill.ensemble, 1)")
    p.add_argument("--undo", nargs="+", default=None, choices=ADJUSTMENT_AXES,
                   help="the undo's components to fit: with --targets undo the others are "
                        "zero, with mixed the teachers' (default: config "
                        "distill.undo_components, all six)")
    p.add_argument("--transfer-data", nargs="+", default=None, metavar="OBJECT=FOLDER",
                   help="take OBJECT's transfer grasps from DATA_ROOT/FOLDER (default: config "
                        "distill.transfer_data)")


def _replicate_arguments(p: argparse.ArgumentParser) -> None:
    """The evaluation and report options ``replicate`` and ``replicate-teacher`` share."""
    p.add_argument("--grasps", type=int, default=100, help="random grasps per object")
    p.add_argument("--eval-seed", type=int, default=1,
                   help="seed of the evaluation's random grasps (the shipped table: 1)")
    p.add_argument("--workers", type=int, default=1, help="simulator processes")
    p.add_argument("--vs", type=Path, nargs="+", default=None, metavar="EVAL",
                   help="`eval --out` folders of another set, on the same grasps: the table "
                        "adds the difference and Welch's p (as `spread --vs`)")
    p.add_argument("--labels", nargs="+", default=None,
                   help="a label for these replicates and one for --vs's (default: OUT's "
                        "name, vs)")
    p.add_argument("--plot", type=Path, default=None, metavar="PNG",
                   help="every replicate's rate as dots (as `spread --plot`)")


def run(args: argparse.Namespace) -> int:
    """Run the chosen subcommand; returns the exit status."""
    config = load_yaml(RegraspConfig, args.config)
    if args.action == "train":
        _train(args.object, _train_config(config, args.object, args.updates, args.seed),
               args.data or Path("runs/regrasp") / args.object, args.grasps, args.workers,
               args.out)
        return 0
    if args.action == "distill":
        config = _distill_config(args, config, args.seed)
        combined = _distilled(args, config)
        save_combined(combined, args.out or args.policies / "combined.pt")
        print(_report_line(combined))
        return 0
    if args.action == "eval":
        combined_path = None if args.individual_only else (args.combined or
                                                           args.policies / "combined.pt")
        print(_evaluate(config, args.objects, args.policies, combined_path, args.out,
                        args.grasps, args.workers, args.seed, act=args.act, fresh=args.fresh,
                        individual=not args.combined_only,
                        need_individual=args.individual_only, judge=args.combined_judge))
        return 0
    if args.action == "replicate":
        return _replicate(args, config)
    if args.action == "replicate-teacher":
        return _replicate_teacher(args, config)
    if args.action == "compare":
        return _compare(args)
    if args.action == "spread":
        return _spread(args)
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
        return _probe(args, config)
    if args.action == "search":
        return _search(args, config)
    if args.action == "mdgps":
        return _mdgps(args, config)
    if args.action == "collect":
        out = args.out or Path("runs/regrasp") / args.object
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


def _train(name: str, config: RegraspConfig, data: Path, grasps: int, workers: int,
           out: Path) -> None:
    """Train ``name``'s teacher into ``out``: ``NAME.pt``, its curve, its rewards printed.

    A killed training resumes from ``out/NAME.reps.pt``.
    """
    learned = train_object(name, config, data, grasps=grasps, workers=workers,
                           checkpoint_path=out / f"{name}.reps.pt")
    save_trained(learned, out / f"{name}.pt", config)
    plot_curve(learned.curve, name, out / f"{name}-curve.png",
               config.reps_for(name).samples_per_update)
    print(f"{name}: rewards {[round(r, 3) for r in learned.curve]}, "
          f"{learned.seconds:.0f} s -> {out / (name + '.pt')}", flush=True)


def _train_config(config: RegraspConfig, name: str, updates: int | None,
                  seed: int | None) -> RegraspConfig:
    """The config ``train`` runs: ``updates`` for ``name``'s search, ``seed`` for all.

    None keeps the config's value.
    """
    if updates is not None:
        config = config.with_reps(name, updates=updates)
    if seed is not None:
        config = dataclasses.replace(config, seed=seed)
    return config


def _distill_config(args: argparse.Namespace, config: RegraspConfig,
                    seed: int | None) -> RegraspConfig:
    """``config`` with the command line's distillation options and seed (None: the config's)."""
    try:
        return dataclasses.replace(config, distill=dataclasses.replace(
            config.distill, targets=args.targets or config.distill.targets,
            undo_components=tuple(args.undo or config.distill.undo_components),
            transfer_data=_pairs(args.transfer_data, "--transfer-data")
            if args.transfer_data else config.distill.transfer_data,
            search_data=tuple(args.search_data or config.distill.search_data),
            search_centre=str(args.centre) if args.centre else config.distill.search_centre,
            seed=config.distill.seed if seed is None else seed,
            ensemble=config.distill.ensemble if args.ensemble is None else args.ensemble))
    except ValueError as err:  # the flags are the user's input: its message, no traceback
        raise SystemExit(str(err)) from None


def _report_line(combined: CombinedPolicy) -> str:
    """The distillation's report (fit errors, timings, seed) on one line."""
    return " ".join(f"{k}={v:.4g}" for k, v in combined.report.items())


def _require_rows(folders: list[Path], prefix: str = "") -> None:
    """Exit naming the first folder that holds no evaluation rows."""
    missing = [str(f) for f in folders if not list(f.glob("*.csv"))]
    if missing:
        raise SystemExit(f"{prefix}no evaluation rows (NAME.csv, written by `gps regrasp "
                         f"eval`) in {missing[0]}")


def _distilled(args: argparse.Namespace, config: RegraspConfig) -> CombinedPolicy:
    """The combined policy distilled from ``args.policies``'s teachers (if it uses them)."""
    trained = ({n: load_trained(args.policies / f"{n}.pt", config)
                for n in config.distill.training_objects}
               if config.distill.uses_teachers else {})
    return distill(trained, args.data_root, config)


def _evaluate(config: RegraspConfig, names: list[str], policies: Path,
              combined_path: Path | None, out: Path, grasps: int, workers: int, seed: int,
              act: str = "sample", fresh: bool = False, individual: bool = True,
              need_individual: bool = False, judge: str = "general") -> str:
    """Evaluate each object into ``out``; the markdown table of every row there.

    An object kept there under the same key (:func:`~regrasp.evaluate.kept_outcomes`) is read
    back, not simulated, unless ``fresh``.

    ``individual``: run each object's own policy ``policies/NAME.pt`` where there is one;
    ``need_individual``: an object without one is an error (``--individual-only``).
    ``judge``: ``own`` has that file's predictor decide the combined policy's regrasps.
    """
    combined = None if combined_path is None else load_combined(combined_path, config)
    for name in names:
        path = policies / f"{name}.pt"
        if need_individual and not path.is_file():
            raise SystemExit(f"--individual-only: no policy {path} for {name!r}")
        own_path = path if path.is_file() and individual else None
        judge_path = path if judge == "own" and combined and path.is_file() else None
        if judge == "own" and combined and judge_path is None:
            print(f"{name}: no {path}, so the general predictor judges its combined regrasps")
        key = evaluation_key(name, config, grasps, seed, act, own_path, combined_path,
                             judge_path)
        outcomes = None if fresh else kept_outcomes(out, name, key)
        if outcomes is None:
            own = None if own_path is None else load_trained(own_path, config)
            judge_model = (None if judge_path is None else
                           own.model if own is not None else
                           load_trained(judge_path, config).model)
            outcomes = evaluate_object(name, config, own, combined, grasps, workers, seed,
                                       act, judge_model)
            write_outcomes(outcomes, name, out, key)
        else:
            print(f"{name}: kept from {out / 'grasps'} (evaluated with the same policy "
                  "files, config, grasps and seed; --fresh simulates it again)")
        write_row(table_row(outcomes), name, out)
    table = markdown_table(read_rows(out))
    atomic_write_text(out / "table.md", table + "\n")
    return table


def _replicate(args: argparse.Namespace, config: RegraspConfig) -> int:
    """``gps regrasp replicate --seeds ...``: distil per seed, evaluate, and the spread."""
    labels = _replicate_labels(args)
    _distill_config(args, config, None)  # bad distillation flags exit before any work
    evals = []
    for seed in args.seeds:
        folder = args.out / f"seed-{seed}"
        if (folder / "combined.pt").is_file():  # its report has timings: keep its bytes
            print(f"seed {seed}: kept {folder / 'combined.pt'}")
        else:
            combined = _distilled(args, _distill_config(args, config, seed))
            save_combined(combined, folder / "combined.pt")
            print(f"seed {seed}: {_report_line(combined)}", flush=True)
        _evaluate(config, args.objects, args.policies, folder / "combined.pt",
                  folder / "eval", args.grasps, args.workers, args.eval_seed, individual=False,
                  judge=args.combined_judge)
        evals.append(folder / "eval")
    return _replicate_report(args, labels, evals, ("combined_1",))


def _replicate_teacher(args: argparse.Namespace, config: RegraspConfig) -> int:
    """``gps regrasp replicate-teacher --object NAME --seeds ...``: the spread over draws.

    Each seed trains the teacher as ``train --seed S`` does, on one data set, and is evaluated
    as ``eval --individual-only`` with the run's config (the draws differ by training alone,
    and each evaluates the same grasps as that command).
    """
    labels = _replicate_labels(args)
    data = args.data or Path("runs/regrasp") / args.object
    if not any(data.glob("chunk-*.npz")):  # one data set for every draw, not one per seed
        raise SystemExit(f"--data: no data set in {data}; collect it first (gps regrasp "
                         f"collect --object {args.object} --out {data})")
    evals = []
    for seed in args.seeds:
        folder = args.out / f"seed-{seed}"
        if (folder / f"{args.object}.pt").is_file():
            print(f"seed {seed}: kept {folder / (args.object + '.pt')}")
        else:
            print(f"seed {seed}: training", flush=True)
            _train(args.object, _train_config(config, args.object, args.updates, seed), data, 0,
                   args.workers, folder)
        _evaluate(config, [args.object], folder, None, folder / "eval", args.grasps,
                  args.workers, args.eval_seed, act=args.act, need_individual=True)
        evals.append(folder / "eval")
    return _replicate_report(args, labels, evals, ("after_1", "after_2", "after_3"))


def _replicate_labels(args: argparse.Namespace) -> list[str]:
    """The replicates' and ``--vs``'s labels; bad ``--seeds``, ``--labels``, ``--vs`` exit."""
    if len(set(args.seeds)) != len(args.seeds):
        raise SystemExit(f"--seeds: {args.seeds} repeat a seed; give each once")
    labels = args.labels or [args.out.name, "vs"][:1 + bool(args.vs)]
    if len(labels) != 1 + bool(args.vs) or len(set(labels)) != len(labels):
        raise SystemExit(f"--labels: {labels}: give {1 + bool(args.vs)} different labels")
    _require_rows(args.vs or [], "--vs: ")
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


def _positive_float(text: str) -> float:
    """An argparse type: a float > 0 (argparse names the flag in its error)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not value > 0:
        raise argparse.ArgumentTypeError(f"must be > 0, got {text}")
    return value


def _pairs(items: list[str], flag: str) -> dict[str, str]:
    """``KEY=VALUE`` strings as a dict; a malformed one exits naming ``flag`` and the item."""
    bad = [i for i in items if i.count("=") != 1 or i.startswith("=") or i.endswith("=")]
    if bad:
        raise SystemExit(f"{flag}: expected OBJECT=FOLDER, got {bad}")
    return dict(i.split("=") for i in items)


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


def _spread(args: argparse.Namespace) -> int:
    """``gps regrasp spread EVAL... [--vs EVAL...]``: replicates summarised per cell."""
    sets = [args.evals] + ([args.vs] if args.vs else [])
    labels = args.labels or ["A", "B"][:len(sets)]
    if len(labels) != len(sets):
        raise SystemExit(f"--labels: {len(labels)} given for {len(sets)} sets of evaluations")
    if len(set(labels)) != len(labels):
        raise SystemExit(f"--labels: {labels} name the same set twice; give each its own")
    _require_rows([f for s in sets for f in s])
    rows = [r for r in replicate_summary(dict(zip(labels, sets, strict=True)))
            if r.column in args.columns]
    if not rows:
        raise SystemExit("the sets share no object whose columns every evaluation holds")
    print(replicate_table(rows))
    if args.plot:
        print(f"wrote {replicate_plot(rows, args.plot)}")
    return 0


def _compare(args: argparse.Namespace) -> int:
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


def _probe_start(config: RegraspConfig, name: str, data: GraspDataset, n: int) -> None:
    """Print the share of the first ``n`` grasps whose start pose has a finger in the object."""
    world = RegraspWorld(config.episode_for(name))
    try:
        depth = np.array([world.start_penetration(o) for o in tqdm(data.offset[:n],
                                                                   desc="start poses")])
    finally:
        world.close()
    inside = depth > 1e-3
    held = data.success[:len(depth)]
    print(f"{name}: a finger > 1 mm inside the object at the start pose in "
          f"{100 * inside.mean():.1f} % of {len(depth)} grasps"
          + (f" (median depth {1e3 * np.median(depth[inside]):.1f} mm; those held "
             f"{100 * held[inside].mean():.1f} %, the others {100 * held[~inside].mean():.1f} %)"
             if inside.any() and (~inside).any() else ""))


def _probe(args: argparse.Namespace, config: RegraspConfig) -> int:
    data_dir = args.data or Path("runs/regrasp") / args.object
    data = load_dataset(data_dir)
    if args.start:
        _probe_start(config, args.object, data, args.start)
    if args.policies:
        _probe_policies(args.policies, config, data)
    if not (args.components or args.simulate or args.oracle or args.ceiling):
        return 0
    model = fitted_model([data_dir], config, data_dir)
    failed = ~data.success
    phi = model.encode(data.tactile[failed])[1]
    offsets = data.offset[failed]
    if args.components:
        print(f"{args.object}: {int(failed.sum())} failed grasps of {len(failed)}; out-of-fold "
              "R² of the hand-frame error from k PCA features")
        print("| k | x | y | z | roll | pitch | yaw |\n|---|---|---|---|---|---|---|")
    for k in args.components:
        r2 = error_r2(phi[:, :k], offsets, seed=config.seed)
        print(f"| {k} | " + " | ".join(f"{v:.2f}" for v in r2) + " |")
    if args.simulate:
        k, n = config.reps.components, min(args.simulate, len(offsets))
        W = least_squares_policy(phi[:, :k], offsets)
        with GraspRunner(config.episode_for(args.object), {"own": model}, "own",
                         args.workers) as runner:
            results = runner.run(compose_adjustment(offsets[:n], phi[:n, :k] @ W.T), "always")
        held = np.mean([r.held for r in results])
        stable = np.mean([r.stable["own"] for r in results])
        print(f"least-squares linear policy ({k} features, fitted on all failed grasps) on the "
              f"first {n}: held {100 * held:.1f} %, predicted stable {100 * stable:.1f} %")
    if args.oracle:
        n = min(args.oracle, len(offsets))
        print(f"oracle regrasps of the first {n} failed grasps (exact undo of some components)")
        print("| undone | held after 1 regrasp |\n|---|---|")
        with GraspRunner(config.episode_for(args.object), {"own": model}, "own",
                         args.workers) as runner:
            for label, dims in ORACLE_SUBSETS.items():
                results = runner.run(compose_adjustment(offsets[:n],
                                                        partial_undo(offsets[:n], dims)), "always")
                print(f"| {label} | {100 * np.mean([r.held for r in results]):.0f} % |")
    if args.ceiling:
        _probe_ceiling(args, config, model, data, failed, phi)
    return 0


def _probe_policies(paths: list[Path], config: RegraspConfig, data: GraspDataset) -> None:
    """Print how well each trained mean map reads the exact undo of the failed grasps (R²).

    Each file is read through its own grasp model; the least-squares map of those features
    (error known, fitted and scored on the same grasps) is the best any linear map of them
    scores, so a map's gap to it is what its search left on the table.
    """
    failed = ~data.success
    offsets = data.offset[failed]
    k = config.reps.components
    print(f"R² of the mean maps' adjustments against the exact undo of the {len(offsets)} failed "
          "grasps (each map on its own grasp model's features)")
    print("| map | x | y | z | roll | pitch | yaw | exploration std x / y / z (mm) |\n"
          "|---|---|---|---|---|---|---|---|")
    for path in paths:
        if not path.is_file():
            raise SystemExit(f"--policies: no file {path}")
        trained = load_trained(path, config)
        phi = trained.model.encode(data.tactile[failed])[1]
        cov = getattr(trained.policy, "cov", None)
        std = (" / ".join(f"{1e3 * v:.1f}" for v in np.sqrt(np.diag(cov)[:3]))
               if cov is not None and cov.shape == (6, 6) else "–")
        rows = {str(path): (trained.correction(phi), std),
                f"least squares on its {k} inputs (error known)": (
                    phi[:, :k] @ least_squares_policy(phi[:, :k], offsets).T, "–")}
        for label, (pred, spread) in rows.items():
            print(f"| {label} | " + " | ".join(f"{v:.2f}" for v in r2_score(pred, offsets))
                  + f" | {spread} |")


def _probe_ceiling(args: argparse.Namespace, config: RegraspConfig, model: GraspModel,
                   data: GraspDataset, failed: np.ndarray, phi: np.ndarray) -> None:
    """Regrasp the ``failed`` grasps with :func:`nonlinear_readout` of their error, per inputs."""
    offsets, n = data.offset[failed], min(args.ceiling, int(failed.sum()))
    rows = {f"tactile, {phi.shape[1]} PCA features": phi}
    if args.with_modalities:
        levels = config.features.temporal_levels
        rows[" + ".join(["tactile"] + args.with_modalities)] = np.hstack(
            [phi] + [pooled(getattr(data, m)[failed], levels) for m in args.with_modalities])
    print(f"{args.object}: the hand-frame error of its {len(offsets)} failed grasps read out of "
          f"fold by boosted trees (R²), and the first {n} regrasped with it, always shaken")
    print("| inputs | x | y | z | roll | pitch | yaw | held after 1 regrasp |\n"
          "|---|---|---|---|---|---|---|---|")
    with GraspRunner(config.episode_for(args.object), {"own": model}, "own",
                     args.workers) as runner:
        for label, inputs in rows.items():
            pred = nonlinear_readout(inputs, offsets, seed=config.seed)
            results = runner.run(compose_adjustment(offsets[:n], pred[:n]), "always")
            print(f"| {label} | " + " | ".join(f"{v:.2f}" for v in r2_score(pred, offsets))
                  + f" | {100 * np.mean([r.held for r in results]):.0f} % |", flush=True)
