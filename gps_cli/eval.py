"""``gps eval generalization|robustness RUN_DIR ...``: the paper's Tables I and II.

Beltran-Hernandez et al., *Learning to Grasp with Primitive Shaped Object Policies*.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from gps_cli.objects import object_list

__all__ = ["add_arguments", "run"]

_PRINTED_ROWS = 12
"""Objects up to which the terminal shows the whole table (a larger set: its summary)."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``gps eval``."""
    from envs.agent import ABLATIONS
    from envs.objects import TEST_SET
    from pipelines.evaluation import AXES
    from pipelines.sweep.backends import BACKENDS

    sub = parser.add_subparsers(dest="experiment", required=True)
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("run_dirs", nargs="+", type=Path, help="finished training runs")
    common.add_argument("--objects", nargs="+", default=list(TEST_SET),
                        help="object names, OBJ/STL/URDF files, folders of them or .txt "
                             "lists of them (default: the six objects of Table I)")
    common.add_argument("--region", nargs=2, type=float, metavar=("X", "Y"),
                        help="side lengths of the placement rectangle, cm (default: the "
                             "policy's training region)")
    common.add_argument("--position-noise", type=float, metavar="CM",
                        help="std of a Gaussian placement jitter, cm (default: the policy's "
                             "training jitter)")
    common.add_argument("--ablate", choices=ABLATIONS,
                        help="withhold from the policy: 'image' shows it the empty scene (the "
                             "object not drawn), 'posture' gives it the nominal posture")
    common.add_argument("--torch-threads", type=int, default=1, metavar="N",
                        help="torch threads per evaluation job (default 1: a rollout runs "
                             "the CNN on one frame at a time, where more threads only wait)")
    common.add_argument("--json", action="store_true",
                        help="print one JSON object on the last line: mean_success and the "
                             "per-cell rates")
    common.add_argument("--seed", type=int, default=0, help="seed of the placements")
    common.add_argument("--out", type=Path, default=Path("runs/eval"),
                        help="directory for the tables and plots (default runs/eval)")
    common.add_argument("--backend", choices=BACKENDS, default="local")
    common.add_argument("--workers", type=int, default=1,
                        help="processes at a time: one job per policy (and axis) "
                             "(default 1: in this process)")
    common.add_argument("--no-progress", action="store_true", help="hide the progress bars")
    common.add_argument("--address", help="Ray cluster address (ray backend; default: local)")
    g = sub.add_parser("generalization", parents=[common],
                       help="success of each policy on each object (Beltran-Hernandez et "
                            "al., Table I)")
    g.add_argument("--trials", type=int, default=20, help="rollouts per object (default 20)")
    g.add_argument("--posture-error", nargs=3, type=float, default=(0.0, 0.0, 0.0),
                   metavar=("X", "Y", "YAW"),
                   help="half-widths of a uniform random posture error per trial, cm, cm and "
                        "degrees (default 0 0 0: exact)")
    g.add_argument("--ceiling", action="store_true",
                   help="also run the scripted grasp from the true posture on every trial's "
                        "placement: each object's ceiling, and the set's figures over the "
                        "objects it grasps (object_set.csv and .png)")
    r = sub.add_parser("robustness", parents=[common],
                       help="success under grasp-posture errors (Beltran-Hernandez et al., "
                            "Table II)")
    r.add_argument("--axis", nargs="+", choices=sorted(AXES), default=["x"],
                   help="error axes (default x, as in Beltran-Hernandez et al.)")
    r.add_argument("--offsets", nargs="+", type=float,
                   help="errors in cm (x, y) or degrees (yaw); default 0.5 1 1.5 cm / 5 10 15°")
    r.add_argument("--trials", type=int, default=5, help="rollouts per test (default 5)")


def run(args: argparse.Namespace) -> int:
    """Evaluate every run directory, print the table(s), write them under ``--out``."""
    from gps.utils.errors import InputError
    from pipelines.evaluation import (
        DEFAULT_OFFSETS,
        PlacementOverride,
        generalization_job,
        load_policy_ref,
        robustness_job,
        summary,
        write_generalization,
        write_robustness,
    )
    from pipelines.evaluation.object_set import write_object_set
    from pipelines.sweep.backends import Job, make_backend

    if args.trials < 1:
        raise InputError(f"--trials must be >= 1, got {args.trials}")
    if args.torch_threads < 1 or args.workers < 1:
        raise InputError("--torch-threads and --workers must be >= 1")
    objects = object_list(args.objects, "--objects")
    start = time.perf_counter()
    refs = [load_policy_ref(d) for d in args.run_dirs]
    backend = make_backend(args.backend, args.workers, args.address)
    threads = args.torch_threads
    error = getattr(args, "posture_error", (0.0, 0.0, 0.0))
    placement = PlacementOverride(
        region=None if args.region is None else (args.region[0] / 100, args.region[1] / 100),
        jitter=None if args.position_noise is None else args.position_noise / 100,
        posture_error=(error[0] / 100, error[1] / 100, error[2]))
    common = {"objects": objects, "trials": args.trials, "placement": placement,
              "seed": args.seed, "threads": threads, "ablate": args.ablate,
              "progress": (not args.no_progress and args.workers == 1
                           and args.backend == "local")}
    lines: list[str] = []
    if args.experiment == "generalization":
        # each policy's objects in one chunk per worker: a set of a hundred runs side by side
        chunks = [c for c in np.array_split(np.array(objects, dtype=object), args.workers)
                  if len(c)]
        jobs = [Job(f"{ref.label} {i + 1}/{len(chunks)}", generalization_job,
                    {"ref": ref, **common, "objects": list(chunk), "ceiling": args.ceiling})
                for ref in refs for i, chunk in enumerate(chunks)]
        parts = backend.run(jobs, desc="generalization")
        results = [{**parts[k * len(chunks)], "conditions": [
            c for part in parts[k * len(chunks):(k + 1) * len(chunks)]
            for c in part["conditions"]]} for k in range(len(refs))]
        tables = [write_generalization(results, args.out)]
        if args.ceiling or len(objects) > _PRINTED_ROWS:
            lines = write_object_set(results, args.out)
    else:
        jobs = [Job(f"{ref.label} {axis}", robustness_job,
                    {"ref": ref, "axis": axis,
                     "offsets": list(args.offsets or DEFAULT_OFFSETS[axis]), **common})
                for axis in args.axis for ref in refs]
        results = backend.run(jobs, desc="robustness")
        tables = list(write_robustness(results, args.out).values())
    for table in tables:
        if len(table.rows) <= _PRINTED_ROWS + 1:  # the objects and the mean row
            print("\n" + table.markdown())
    for line in lines:
        print(line)
    print(f"tables and plots in {args.out}; wall time {time.perf_counter() - start:.0f} s")
    if args.json:
        print(json.dumps(summary(results)))
    return 0
