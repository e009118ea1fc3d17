"""``gps regrasp``'s command line: every subcommand's options."""

from __future__ import annotations

import argparse
from pathlib import Path

from regrasp.config import ADJUSTMENT_AXES, TARGETS
from regrasp.evaluate import ACTS
from regrasp.predictor import MODALITIES
from regrasp.replicates import RATE_COLUMNS

DEFAULT_CONFIG = Path(__file__).resolve().parents[2] / "configs" / "regrasp.yaml"


DATA_ROOT = Path("runs/regrasp")
POLICIES = DATA_ROOT / "policies"


JUDGES = ("general", "own")


JUDGE_HELP = ("which predictor decides the grasps the combined policy regrasps: the general "
               "one (the combined policy's, the shipped table's) or the object's own "
               "(POLICIES/NAME.pt's, as the individual columns; the general one where there "
               "is none): the combined and individual columns then differ by policy alone")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Register the subcommands and their options."""
    parser.add_argument("--config", type=Path, default=DEFAULT_CONFIG, help="run config YAML")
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
    pr.add_argument("--svm-c", type=positive_float, default=1.0,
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
    t.add_argument("--out", type=Path, default=POLICIES)
    se = sub.add_parser("search", help="per failed transfer grasp, a local search around its "
                        "prior correction, paid by the REPS reward (distill --targets search)")
    se.add_argument("--policies", type=Path, default=POLICIES)
    se.add_argument("--data-root", type=Path, default=DATA_ROOT)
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
    md.add_argument("--policies", type=Path, default=POLICIES, help="the teachers' folder")
    md.add_argument("--data-root", type=Path, default=DATA_ROOT)
    md.add_argument("--iterations", type=int, default=None,
                    help="search-and-distil iterations (default: config mdgps.iterations); a "
                         "rerun with more extends the run in --out")
    md.add_argument("--out", type=Path, default=Path("runs/regrasp/mdgps"),
                    help="the run's folder: searches, students, summary.md / .png")
    md.add_argument("--workers", type=int, default=1, help="simulator processes")
    d = sub.add_parser("distill", help="the combined policy from the trained linear ones")
    distill_arguments(d)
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
    e.add_argument("--policies", type=Path, default=POLICIES)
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
                   help=JUDGE_HELP)
    e.add_argument("--fresh", action="store_true",
                   help="simulate every object, even one kept under the same key (after "
                        "changing the simulator's code)")
    rp = sub.add_parser("replicate", help="distil with each of several seeds and evaluate "
                        "each combined policy on the same grasps: the spread over "
                        "distillations of one teacher set")
    distill_arguments(rp)
    rp.add_argument("--seeds", type=int, nargs="+", required=True,
                    help="distillation seeds (the split and the initial weights)")
    rp.add_argument("--objects", nargs="+", default=["cylinder", "box", "ball", "novel"])
    rp.add_argument("--combined-judge", choices=JUDGES, default="general",
                    help=JUDGE_HELP)
    rp.add_argument("--out", type=Path, required=True,
                    help="folder: OUT/seed-N/combined.pt and OUT/seed-N/eval per seed; a "
                         "rerun resumes: a seed's combined.pt is kept and its evaluated "
                         "objects are read back (delete OUT, or use another, after changing "
                         "the teachers)")
    replicate_arguments(rp)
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
    rt.add_argument("--from", dest="from_dir", type=Path, default=None, metavar="FROM",
                    help="an earlier replicate-teacher --out of this config with fewer "
                         "updates: each seed's search goes on from FROM/seed-N's checkpoint "
                         "(--updates more than it holds), not from scratch; FROM is kept")
    rt.add_argument("--act", choices=ACTS, default="sample",
                    help="how the policies act in the evaluation (as `eval --act`)")
    rt.add_argument("--out", type=Path, required=True,
                    help="folder: OUT/seed-N/OBJECT.pt (with its curve) and OUT/seed-N/eval "
                         "per seed; a rerun resumes: a trained seed is kept, a killed "
                         "training goes on from its REPS checkpoint, and evaluated seeds are "
                         "read back; a seed trained with other reps values is refused")
    replicate_arguments(rt)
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
                        "distillation seeds), and sets compared with the first (Welch's "
                        "t-test)")
    sp.add_argument("evals", type=Path, nargs="+", metavar="EVAL",
                    help="`eval --out` folders, one per replicate, best on the same grasps "
                         "(the same --seed and --grasps), so that only the policies differ")
    sp.add_argument("--vs", type=Path, nargs="+", action="append", default=None,
                    metavar="EVAL",
                    help="another set's folders (repeat --vs for more sets): the table adds "
                         "each set's mean minus the first's and Welch's two-sided p over the "
                         "replicates")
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
                        "inputs, and reps.modalities' with them), always shaken")
    q.add_argument("--oracle", type=int, default=0, metavar="N",
                   help="regrasp N failed grasps undoing their exact error, in parts (which "
                        "errors fail grasps), always shaken")
    q.add_argument("--ceiling", type=int, default=0, metavar="N",
                   help="regrasp N failed grasps with their error read out of fold by boosted "
                        "trees: from the 20 PCA features, then with --with's modalities too")
    q.add_argument("--with", dest="with_modalities", nargs="*", default=["fingers", "wrench"],
                   choices=MODALITIES[1:], help="modalities beside the tactile features in "
                   "--ceiling's second row (default: fingers wrench)")
    q.add_argument("--hold-map", type=int, default=0, metavar="ROUNDS",
                   help="fit the linear policy to the hold, error known: ROUNDS trust-region "
                        "steps from the least-squares map on the first half's failed grasps, "
                        "each scored on the second half's in the simulator")
    q.add_argument("--radius", type=float, default=0.5,
                   help="--hold-map's step: RMS change of the adjustments, cm and tens of "
                        "degrees (default 0.5)")
    q.add_argument("--policies", type=Path, nargs="+", default=[], metavar="FILE",
                   help="trained policy files (`train`'s OBJECT.pt): the R² of each mean map's "
                        "adjustment against the failed grasps' exact undo, beside the "
                        "least-squares map's in sample, and its final exploration std")
    q.add_argument("--start", type=int, default=0, metavar="N",
                   help="of the data set's first N grasps, how many start with a finger inside "
                        "the object (episode.approach_clearance says where the arm starts)")
    q.add_argument("--workers", type=int, default=1, help="simulator processes")


def distill_arguments(p: argparse.ArgumentParser) -> None:
    """The options of what a distillation fits (``distill`` and ``replicate`` share them)."""
    p.add_argument("--policies", type=Path, default=POLICIES)
    p.add_argument("--data-root", type=Path, default=DATA_ROOT)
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


def replicate_arguments(p: argparse.ArgumentParser) -> None:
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


def positive_float(text: str) -> float:
    """An argparse type: a float > 0 (argparse names the flag in its error)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not value > 0:
        raise argparse.ArgumentTypeError(f"must be > 0, got {text}")
    return value
