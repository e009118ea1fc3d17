"""Seed 000 Table 1: grasp success after 0–3 regrasps (individual) and 1 (combined).

Random grasps of one object (always shaken, so every grasp's outcome is known). A grasp its
predictor calls unstable is regrasped: the individual policy samples a fresh adjustment for
each of up to ``max_regrasps`` regrasps (seed 000 §3.2: "sampling the policy several times"),
stopping once its object's predictor calls the grasp stable; the deterministic combined policy
regrasps once, judged by the general predictor. "Success after k regrasps" is the share of
random grasps whose last grasp by then held.

With ``act="mean"`` the individual policy acts by its mean map instead, as the combined
policy does: the learned policy without REPS's exploration noise. The seed samples; the mean
tells what the learned map itself recovers (``docs/regrasp.md``, round 13).
"""

from __future__ import annotations

import csv
import io
from pathlib import Path

import numpy as np

from envs.regrasp_world import compose_adjustment
from gps.utils.io import atomic_write_text
from regrasp.combined import GENERAL, CombinedPolicy
from regrasp.config import RegraspConfig
from regrasp.policy import RegraspPolicy
from regrasp.runner import GraspRunner
from regrasp.train import TrainedObject

__all__ = ["ACTS", "COLUMNS", "evaluate_object", "individual_adjustments", "markdown_table",
           "read_rows", "write_row"]

COLUMNS = ("object", "grasps", "after_0", "after_1", "after_2", "after_3", "combined_1",
           "predictor_accuracy")

ACTS = ("sample", "mean")
"""How an individual policy acts in the evaluation: a sampled adjustment (the seed's) or its
mean."""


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


def evaluate_object(name: str, config: RegraspConfig, trained: TrainedObject | None,
                    combined: CombinedPolicy, grasps: int = 100, workers: int = 1,
                    seed: int = 1, act: str = "sample") -> dict[str, float]:
    """One Table 1 row; the ``after_k`` columns are NaN without an individual policy.

    Args:
        name: Object.
        config: Run config (episode, ``reps.max_regrasps``).
        trained: The object's own policy and grasp model, or None (the novel object).
        combined: The combined policy and its general grasp model.
        grasps: Random initial grasps.
        workers: Simulator processes.
        seed: Seed of the random grasps and of the policy samples.
        act: ``sample`` or ``mean``, how the individual policy acts
            (:func:`individual_adjustments`); the combined column is the same either way.
    """
    _check_act(act)
    episode = config.episode_for(name)
    models = combined.models()
    if trained is not None:
        models["own"] = trained.model
    rng = np.random.default_rng([seed, 3])
    offsets = rng.normal(0.0, episode.noise_std, (grasps, 6))
    row: dict[str, float] = {"grasps": grasps}
    with GraspRunner(episode, models, GENERAL, workers) as runner:
        first = runner.run(offsets, "always", progress=f"{name}: first grasps")
        held0 = np.array([r.held for r in first])
        judge = "own" if trained is not None else GENERAL
        verdict = np.array([r.stable[judge] for r in first])
        row["after_0"] = held0.mean()
        row["predictor_accuracy"] = float(np.mean(verdict == held0))
        failed = [i for i, r in enumerate(first) if not r.stable[GENERAL]]
        held = held0.copy()
        if failed:
            phi = {m: np.array([first[i].phi[m] for i in failed]) for m in combined.models()}
            moved = compose_adjustment(offsets[failed], combined.correction(phi))
            held[failed] = [r.held for r in runner.run(moved, "always",
                                                         progress=f"{name}: combined")]
        row["combined_1"] = held.mean()
        if trained is None:
            row.update({f"after_{k}": float("nan") for k in (1, 2, 3)})
            return row
        held = held0.copy()
        chains = {i: (offsets[i], first[i]) for i in np.flatnonzero(~verdict)}
        for r in range(1, config.reps.max_regrasps + 1):
            ids = list(chains)
            if not ids:
                row[f"after_{r}"] = held.mean()
                continue
            own = np.array([chains[i][1].phi["own"] for i in ids])
            moved = compose_adjustment(np.array([chains[i][0] for i in ids]),
                                       individual_adjustments(trained.policy, own, act, rng))
            results = runner.run(moved, "always", progress=f"{name}: regrasp {r}")
            for i, o, res in zip(ids, moved, results, strict=True):
                held[i] = res.held
                chains[i] = (o, res)
                if res.stable["own"]:
                    del chains[i]
            row[f"after_{r}"] = held.mean()
    return row


def write_row(row: dict[str, float], name: str, folder: Path) -> Path:
    """Write one object's row to ``folder/NAME.csv`` atomically."""
    buf = io.StringIO()
    writer = csv.DictWriter(buf, COLUMNS)
    writer.writeheader()
    writer.writerow({"object": name, **{k: row[k] for k in COLUMNS[1:]}})
    return atomic_write_text(Path(folder) / f"{name}.csv", buf.getvalue())


def read_rows(folder: Path) -> list[dict[str, str]]:
    """Every object's row in ``folder`` (cylinder, box, ball, novel first)."""
    order = {"cylinder": 0, "box": 1, "ball": 2, "novel": 3}
    rows = [next(csv.DictReader(f.open())) for f in Path(folder).glob("*.csv")]
    return sorted(rows, key=lambda r: (order.get(r["object"], 9), r["object"]))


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
