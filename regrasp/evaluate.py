"""Seed 000 Table 1: grasp success after 0–3 regrasps (individual) and 1 (combined).

Random grasps of one object (always shaken, so every grasp's outcome is known). A grasp its
predictor calls unstable is regrasped: the individual policy samples a fresh adjustment for
each of up to ``max_regrasps`` regrasps (seed 000 §3.2: "sampling the policy several times"),
stopping once its object's predictor calls the grasp stable; the deterministic combined policy
regrasps once, judged by the general predictor (or, to compare the two policies alone, by
the object's own). "Success after k regrasps" is the share of random grasps whose last grasp
by then held. Either policy may be left out: its columns are then NaN and the other's
outcomes are unchanged, grasp for grasp.

With ``act="mean"`` the individual policy acts by its mean map instead, as the combined
policy does: the learned policy without REPS's exploration noise. The seed samples; the mean
tells what the learned map itself recovers (``docs/regrasp-rounds.md``, round 13).

Beside each object's row, every grasp's outcomes are kept (:class:`EvalOutcomes`, written to
``grasps/NAME.csv``). The random grasps depend on the seed only, so two evaluations with the
same seed hold the same grasps, and :func:`paired_comparison` compares them grasp by grasp
(McNemar's exact test): the grasps both policies hold or both drop cancel, which two rates'
independent standard errors cannot use.

Each per-grasp file has a key beside it (:func:`evaluation_key`: the grasps, seed and act,
the run config and the policy files' digests). An evaluation killed part way through keeps
the objects it finished, and a rerun with the same key reads them back
(:func:`kept_outcomes`) instead of simulating them again: same seed, same outcomes.
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import NamedTuple

import numpy as np
from scipy.stats import binomtest

from envs.regrasp_world import compose_adjustment
from gps.utils.config import to_dict
from gps.utils.io import atomic_write_text
from regrasp.combined import GENERAL, CombinedPolicy
from regrasp.config import RegraspConfig
from regrasp.data import stacked
from regrasp.model import GraspModel
from regrasp.policy import RegraspPolicy
from regrasp.predictor import verdict_counts
from regrasp.runner import GraspRunner
from regrasp.train import TrainedObject

__all__ = ["ACTS", "COLUMNS", "EvalOutcomes", "comparison_table", "evaluate_object",
           "evaluation_key", "individual_adjustments", "kept_outcomes", "markdown_table",
           "paired_comparison", "pooled_outcomes", "read_outcomes", "read_rows", "table_order",
           "table_row", "verdict_errors", "write_outcomes", "write_row"]

COLUMNS = ("object", "grasps", "after_0", "after_1", "after_2", "after_3", "combined_1",
           "predictor_accuracy")

ACTS = ("sample", "mean")
"""How an individual policy acts in the evaluation: a sampled adjustment (the seed's) or its
mean."""


_ORDER = {"cylinder": 0, "box": 1, "ball": 2, "novel": 3}

OFFSET_COLUMNS = ("x", "y", "z", "roll", "pitch", "yaw")
"""The initial grasp offset's columns in ``grasps/NAME.csv``."""


class EvalOutcomes(NamedTuple):
    """One object's evaluation grasp by grasp, in the order of its random grasps."""

    offsets: np.ndarray
    """Initial grasp offsets (n, 6): the same for every evaluation with the same seed."""
    predicted: np.ndarray
    """The judging predictor's verdict on the initial grasp, stable or not (n,) bool."""
    held: np.ndarray
    """Held after k = 0 … 3 regrasps by the individual policy (n, 4), 0/1; NaN after k ≥ 1
    without one."""
    combined: np.ndarray
    """Held after the combined policy's one regrasp (n,), 0/1; NaN without one."""


def table_row(outcomes: EvalOutcomes) -> dict[str, float]:
    """The object's Table 1 row: every column's share of grasps held."""
    row = {"grasps": len(outcomes.offsets), "combined_1": float(outcomes.combined.mean()),
           "predictor_accuracy": float(np.mean(outcomes.predicted == outcomes.held[:, 0]))}
    row.update({f"after_{k}": float(outcomes.held[:, k].mean()) for k in range(4)})
    return row


def _check_act(act: str) -> None:
    if act not in ACTS:
        raise ValueError(f"act must be one of {ACTS}, got {act!r}")


def individual_adjustments(policy: RegraspPolicy, phi: np.ndarray, act: str,
                           rng: np.random.Generator) -> np.ndarray:
    """Adjustments (n, 6) of ``policy`` for features ``phi`` (n, ≥ k), one per grasp.

    ``act="sample"`` draws each from the policy (``rng`` advances); ``"mean"`` is the mean
    map, the most probable mode's for a mixture (``rng`` untouched).
    """
    _check_act(act)
    phi = np.asarray(phi, dtype=np.float64).reshape(len(phi), -1)
    if act == "mean":
        return policy.act(phi)
    return np.array([policy.explore(f, rng)[0] for f in phi]).reshape(-1, 6)


_JUDGE = "combined_judge"


def evaluate_object(name: str, config: RegraspConfig, trained: TrainedObject | None,
                    combined: CombinedPolicy | None, grasps: int = 100, workers: int = 1,
                    seed: int = 1, act: str = "sample",
                    combined_judge: GraspModel | None = None) -> EvalOutcomes:
    """One object's evaluation, grasp by grasp (its Table 1 row is :func:`table_row`).

    Args:
        name: Object.
        config: Run config (episode, the object's ``reps.max_regrasps``, at most 3).
        trained: The object's own policy and grasp model, or None (the novel object: the
            ``held`` columns after k ≥ 1 are NaN).
        combined: The combined policy and its general grasp model, or None (its column is
            NaN; the individual columns are the same grasp for grasp as with one: the
            combined policy draws nothing from the generator).
        grasps: Random initial grasps.
        workers: Simulator processes.
        seed: Seed of the random grasps and of the policy samples.
        act: ``sample`` or ``mean``, how the individual policy acts
            (:func:`individual_adjustments`); the combined column is the same either way.
        combined_judge: The predictor that decides which grasps the combined policy
            regrasps; None: the combined policy's general one (the shipped table's). The
            object's own predictor here makes the combined and the individual columns differ
            by their policies alone (round 19); without an individual policy, it also gives
            the verdict column.
    """
    _check_act(act)
    if trained is None and combined is None:
        raise ValueError(f"{name}: nothing to evaluate (neither an individual nor a combined "
                         "policy)")
    max_regrasps = config.reps_for(name).max_regrasps
    if max_regrasps > 3:
        raise ValueError(f"{name}: reps.max_regrasps={max_regrasps}: Table 1 has columns for "
                         "up to 3 regrasps")
    episode = config.episode_for(name)
    models = combined.models() if combined is not None else {}
    if trained is not None:
        models["own"] = trained.model
    decides = GENERAL
    if trained is not None and combined_judge is trained.model:
        decides = "own"  # already in the runner: not encoded twice per grasp
    elif combined_judge is not None:
        models[_JUDGE] = combined_judge
        decides = _JUDGE
    judge = "own" if trained is not None else decides
    rng = np.random.default_rng([seed, 3])
    offsets = rng.normal(0.0, episode.noise_std, (grasps, 6))
    held = np.full((grasps, 4), np.nan)
    with GraspRunner(episode, models, judge, workers) as runner:  # every grasp is shaken
        first = runner.run(offsets, "always", progress=f"{name}: first grasps")
        held0 = np.array([r.held for r in first], dtype=np.float64)
        verdict = np.array([r.stable[judge] for r in first])
        held[:, 0] = held0
        after_combined = np.full(grasps, np.nan)
        if combined is not None:
            after_combined = held0.copy()
            failed = [i for i, r in enumerate(first) if not r.stable[decides]]
            if failed:
                phi = {m: np.array([first[i].phi[m] for i in failed])
                       for m in combined.models()}
                moved = compose_adjustment(offsets[failed], combined.correction(phi))
                after_combined[failed] = [r.held for r in runner.run(
                    moved, "always", progress=f"{name}: combined")]
        outcomes = EvalOutcomes(offsets, verdict, held, after_combined)
        if trained is None:
            return outcomes
        current = held0.copy()
        chains = {i: (offsets[i], first[i]) for i in np.flatnonzero(~verdict)}
        for r in range(1, 4):
            ids = list(chains) if r <= max_regrasps else []
            if ids:
                own = np.array([chains[i][1].phi["own"] for i in ids])
                moved = compose_adjustment(np.array([chains[i][0] for i in ids]),
                                           individual_adjustments(trained.policy,
                                                                  trained.inputs(own), act, rng))
                results = runner.run(moved, "always", progress=f"{name}: regrasp {r}")
                for i, o, res in zip(ids, moved, results, strict=True):
                    current[i] = res.held
                    chains[i] = (o, res)
                    if res.stable["own"]:
                        del chains[i]
            held[:, r] = current
    return outcomes


def _digest(path: Path | None) -> str | None:
    return None if path is None else hashlib.sha256(Path(path).read_bytes()).hexdigest()


def evaluation_key(name: str, config: RegraspConfig, grasps: int, seed: int, act: str,
                   own: Path | None, combined: Path | None,
                   combined_judge: Path | None = None) -> dict[str, object]:
    """What one object's evaluation outcomes depend on, as plain JSON data.

    The object, its number of grasps, the seed and ``act``; the whole run config (the
    episode, the object's ``max_regrasps``, the features the files' grasp models are rebuilt
    with, and settings that do not matter here, to err on the side of re-evaluating); and the
    SHA-256 of the individual policy's and the combined policy's files, None for one left
    out, and of the file whose grasp model judges the combined policy's grasps (None: the
    combined policy's own). The worker count is not in it: the outcomes do not depend on it.
    Nor is the code: after changing the simulator, evaluate afresh (``gps regrasp eval
    --fresh``).
    """
    # mdgps is how students are made, not how a file is evaluated: left out, so that keys
    # kept before it existed stay valid
    settings = {k: v for k, v in to_dict(config).items() if k != "mdgps"}
    key = {"object": name, "grasps": int(grasps), "seed": int(seed), "act": act,
           "own": _digest(own), "combined": _digest(combined), "config": settings}
    if combined_judge is not None:  # only when set: keys kept before it stay valid
        key["combined_judge"] = _digest(combined_judge)
    return dict(json.loads(json.dumps(key)))  # JSON's own form: tuples as lists


def _key_path(folder: Path, name: str) -> Path:
    return Path(folder) / "grasps" / f"{name}.key.json"


def kept_outcomes(folder: Path, name: str, key: dict[str, object]) -> EvalOutcomes | None:
    """The outcomes that ``folder`` keeps for ``name`` if they were evaluated under ``key``.

    None when there are none, or their key differs (other policies, config, grasps, seed or
    act), or they were written without a key.
    """
    path = _key_path(folder, name)
    if not path.is_file() or json.loads(path.read_text()) != key:
        return None
    return read_outcomes(folder, name)


def write_outcomes(outcomes: EvalOutcomes, name: str, folder: Path,
                   key: dict[str, object] | None = None) -> Path:
    """Write one object's per-grasp outcomes to ``folder/grasps/NAME.csv`` atomically.

    Columns: the offset (exact: ``repr`` of each float), ``predicted_stable``, ``held_0`` …
    ``held_3`` and ``combined_1`` (1 held, 0 dropped, empty without the policy). ``key``
    (:func:`evaluation_key`) is written beside it, after it, so that a file is only ever
    read back under the key it was evaluated with; an older key is removed first.
    """
    _key_path(folder, name).unlink(missing_ok=True)
    buf = io.StringIO()
    writer = csv.writer(buf)
    writer.writerow([*OFFSET_COLUMNS, "predicted_stable", *(f"held_{k}" for k in range(4)),
                     "combined_1"])
    for o, p, h, c in zip(*outcomes, strict=True):
        writer.writerow([*(repr(float(v)) for v in o), int(p),
                         *(_cell(v) for v in h), _cell(c)])
    path = atomic_write_text(Path(folder) / "grasps" / f"{name}.csv", buf.getvalue())
    if key is not None:
        atomic_write_text(_key_path(folder, name), json.dumps(key, indent=1))
    return path


def _cell(v: float) -> str | int:
    return "" if np.isnan(v) else int(v)


def read_outcomes(folder: Path, name: str) -> EvalOutcomes:
    """One object's per-grasp outcomes from ``folder/grasps/NAME.csv`` (:func:`write_outcomes`).

    Raises:
        FileNotFoundError: the evaluation kept no per-grasp file for ``name`` (it predates
            them, or did not evaluate that object).
    """
    path = Path(folder) / "grasps" / f"{name}.csv"
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no per-grasp outcomes of {name!r} (an evaluation "
                                "before they were kept, or another object)")
    with path.open() as f:
        rows = list(csv.DictReader(f))

    def col(key: str) -> np.ndarray:
        return np.array([float(r[key]) if r[key] != "" else np.nan for r in rows])

    return EvalOutcomes(np.stack([col(k) for k in OFFSET_COLUMNS], axis=1),
                        col("predicted_stable").astype(bool),
                        np.stack([col(f"held_{k}") for k in range(4)], axis=1),
                        col("combined_1"))


def pooled_outcomes(parts: Sequence[EvalOutcomes]) -> EvalOutcomes:
    """Several evaluations of one object as one, their grasps one after another.

    Replicates on other grasp seeds (``eval --seed``) pooled this way give McNemar's test the
    discordant grasps of all of them: 1500 grasps tell a 3-point gap where 300 do not.
    """
    if not parts:
        raise ValueError("no evaluations to pool")
    return stacked(parts)


def _rates(o: EvalOutcomes) -> dict[str, np.ndarray]:
    """Each Table 1 rate column's per-grasp outcomes (0/1, NaN where not evaluated)."""
    columns = {f"after_{k}": o.held[:, k] for k in range(4)}
    columns["combined_1"] = o.combined
    return columns


def paired_comparison(a: EvalOutcomes, b: EvalOutcomes,
                      columns: tuple[str, str] | None = None) -> list[dict[str, float | str]]:
    """Two evaluations of the same grasps compared grasp by grasp, per Table 1 column.

    Per column: both rates, the grasps only A holds and only B holds, and McNemar's exact
    two-sided p-value, the binomial test of B's share of those discordant grasps against ½
    (under "no difference" each discordant grasp is equally likely to go either way).
    ``columns = (CA, CB)`` compares A's column CA with B's CB instead, one row (e.g. an
    individual policy's ``after_1`` against a combined policy's ``combined_1``).

    Raises:
        ValueError: the evaluations' grasps differ (another seed, grasp count or noise), or
            a column is not a rate column.
    """
    if a.offsets.shape != b.offsets.shape or not np.array_equal(a.offsets, b.offsets):
        raise ValueError(f"the evaluations hold different grasps ({len(a.offsets)} and "
                         f"{len(b.offsets)}, or other offsets): run both with the same "
                         "--seed and --grasps")
    ra, rb = _rates(a), _rates(b)
    if columns is None:
        pairs = {c: (ra[c], rb[c]) for c in ra}
    else:
        bad = [c for c in columns if c not in ra]
        if bad:
            raise ValueError(f"columns {bad}: not rate columns {list(ra)}")
        pairs = {f"{columns[0]} : {columns[1]}": (ra[columns[0]], rb[columns[1]])}
    rows: list[dict[str, float | str]] = []
    for column, (x, y) in pairs.items():
        if np.isnan(x).any() or np.isnan(y).any():
            continue
        a_only, b_only = int(np.sum((x == 1) & (y == 0))), int(np.sum((x == 0) & (y == 1)))
        p = binomtest(b_only, a_only + b_only).pvalue if a_only + b_only else 1.0
        rows.append({"column": column, "a": float(x.mean()), "b": float(y.mean()),
                     "a_only": a_only, "b_only": b_only, "p": float(p)})
    return rows


def verdict_errors(o: EvalOutcomes) -> tuple[int, int, int]:
    """The judging predictor's errors on the first grasps: (failed, called stable, held).

    The counts are the failed first grasps, the failed ones it called stable and the held
    ones it called unstable (:func:`~regrasp.predictor.verdict_counts`).
    """
    return verdict_counts(o.predicted, o.held[:, 0] == 1)


def comparison_table(comparisons: dict[str, list[dict[str, float | str]]],
                     labels: tuple[str, str] = ("A", "B")) -> str:
    """:func:`paired_comparison`'s rows per object as a markdown table (rates in percent)."""
    a, b = labels
    lines = [f"| object | column | {a} % | {b} % | {b} − {a} | only {a} holds | only {b} "
             "holds | McNemar p |", "|---|---|---|---|---|---|---|---|"]
    for name, rows in comparisons.items():
        for r in rows:
            ra, rb = 100 * float(r["a"]), 100 * float(r["b"])
            lines.append(f"| {name} | {r['column']} | {ra:.1f} | {rb:.1f} | {rb - ra:+.1f} | "
                         f"{r['a_only']} | {r['b_only']} | {float(r['p']):.3g} |")
    return "\n".join(lines)


def write_row(row: dict[str, float], name: str, folder: Path) -> Path:
    """Write one object's row to ``folder/NAME.csv`` atomically."""
    buf = io.StringIO()
    writer = csv.DictWriter(buf, COLUMNS)
    writer.writeheader()
    writer.writerow({"object": name, **{k: row[k] for k in COLUMNS[1:]}})
    return atomic_write_text(Path(folder) / f"{name}.csv", buf.getvalue())


def read_rows(folder: Path) -> list[dict[str, str]]:
    """Every object's row in ``folder`` (cylinder, box, ball, novel first)."""
    rows = {r["object"]: r for r in (next(csv.DictReader(f.open()))
                                     for f in Path(folder).glob("*.csv"))}
    return [rows[n] for n in table_order(rows)]


def table_order(names: Iterable[str]) -> list[str]:
    """Object names in Table 1's order: cylinder, box, ball, novel, then others by name."""
    return sorted(names, key=lambda n: (_ORDER.get(n, len(_ORDER)), n))


def markdown_table(rows: list[dict[str, str]]) -> str:
    """Seed 000 Table 1 in markdown, success rates in percent, and the table's sampling error.

    The error line gives ``50/√n`` points, the largest binomial standard error of a rate over
    the smallest row's ``n`` grasps: two policies whose rates differ by less than about twice
    that are not told apart by this evaluation.
    """
    def pct(v: str) -> str:
        return "–" if v == "nan" else f"{100 * float(v):.1f}"

    lines = ["| Object | grasps | 0 regrasps | 1 | 2 | 3 | combined, 1 regrasp | predictor acc. |",
             "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['object']} | {r['grasps']} | " + " | ".join(
            pct(r[c]) for c in COLUMNS[2:]) + " |")
    if rows:
        n = min(int(r["grasps"]) for r in rows)
        lines.append(f"\nOne binomial standard error at {n} grasps: ±{50 / n ** 0.5:.1f} points "
                     "at a 50 % rate (95 % interval ±1.96 s.e.).")
    return "\n".join(lines)
