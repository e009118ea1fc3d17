"""The steps several ``gps regrasp`` subcommands share.

Train a teacher, distil, evaluate into a folder, and the configs their options give.
"""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

from gps.utils.io import atomic_write_text
from gps_cli.regrasp.parser import DATA_ROOT
from regrasp.combined import CombinedPolicy, distill, load_combined
from regrasp.config import RegraspConfig
from regrasp.evaluate import (
    evaluate_object,
    evaluation_key,
    kept_outcomes,
    markdown_table,
    read_rows,
    table_row,
    write_outcomes,
    write_row,
)
from regrasp.train import load_trained, plot_curve, save_trained, train_object


def data_folder(given: Path | None, name: str) -> Path:
    """An object's data set folder: the one given, else ``runs/regrasp/NAME``."""
    return given or DATA_ROOT / name


def train_teacher(name: str, config: RegraspConfig, data: Path, grasps: int, workers: int,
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


def train_config(config: RegraspConfig, name: str, updates: int | None,
                  seed: int | None) -> RegraspConfig:
    """The config ``train`` runs: ``updates`` for ``name``'s search, ``seed`` for all.

    None keeps the config's value.
    """
    if updates is not None:
        config = config.with_reps(name, updates=updates)
    if seed is not None:
        config = dataclasses.replace(config, seed=seed)
    return config


def distill_config(args: argparse.Namespace, config: RegraspConfig,
                    seed: int | None) -> RegraspConfig:
    """``config`` with the command line's distillation options and seed (None: the config's)."""
    try:
        return dataclasses.replace(config, distill=dataclasses.replace(
            config.distill, targets=args.targets or config.distill.targets,
            undo_components=tuple(args.undo or config.distill.undo_components),
            transfer_data=pairs(args.transfer_data, "--transfer-data")
            if args.transfer_data else config.distill.transfer_data,
            search_data=tuple(args.search_data or config.distill.search_data),
            search_centre=str(args.centre) if args.centre else config.distill.search_centre,
            seed=config.distill.seed if seed is None else seed,
            ensemble=config.distill.ensemble if args.ensemble is None else args.ensemble))
    except ValueError as err:  # the flags are the user's input: its message, no traceback
        raise SystemExit(str(err)) from None


def pairs(items: list[str], flag: str) -> dict[str, str]:
    """``KEY=VALUE`` strings as a dict; a malformed one exits naming ``flag`` and the item."""
    bad = [i for i in items if i.count("=") != 1 or i.startswith("=") or i.endswith("=")]
    if bad:
        raise SystemExit(f"{flag}: expected OBJECT=FOLDER, got {bad}")
    return dict(i.split("=") for i in items)


def report_line(combined: CombinedPolicy) -> str:
    """The distillation's report (fit errors, timings, seed) on one line."""
    return " ".join(f"{k}={v:.4g}" for k, v in combined.report.items())


def require_rows(folders: list[Path], prefix: str = "") -> None:
    """Exit naming the first folder that holds no evaluation rows."""
    missing = [str(f) for f in folders if not list(f.glob("*.csv"))]
    if missing:
        raise SystemExit(f"{prefix}no evaluation rows (NAME.csv, written by `gps regrasp "
                         f"eval`) in {missing[0]}")


def distilled(args: argparse.Namespace, config: RegraspConfig) -> CombinedPolicy:
    """The combined policy distilled from ``args.policies``'s teachers (if it uses them)."""
    trained = ({n: load_trained(args.policies / f"{n}.pt", config)
                for n in config.distill.training_objects}
               if config.distill.uses_teachers else {})
    return distill(trained, args.data_root, config)


def evaluate_into(config: RegraspConfig, names: list[str], policies: Path,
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
