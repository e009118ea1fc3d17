"""Replicated evaluations: a cell's spread over folders, and two sets by Welch's t-test."""

import numpy as np
import pytest
import torch
import yaml
from scipy.stats import t as student_t
from test_combined import _with_errors, _write
from test_predictor import _synthetic

from gps_cli.main import main
from regrasp.evaluate import read_rows, write_row
from regrasp.replicates import replicate_summary, replicate_table


def _evals(root, label, combined, novel=True):
    """One evaluation folder per box combined rate; the novel object has no own policy."""
    folders = []
    for i, c in enumerate(combined):
        folder = root / f"{label}{i}"
        row = {"grasps": 300, "after_0": 0.4, "after_1": 0.6 + 0.01 * i, "after_2": np.nan,
               "after_3": np.nan, "combined_1": c, "predictor_accuracy": 0.9}
        write_row(row, "box", folder)
        if novel:
            write_row({**row, "after_1": np.nan}, "novel", folder)
        folders.append(folder)
    return folders


def _replaced(path, old, new):
    """A copy of the config ``path`` with ``old`` replaced by ``new``."""
    copy = path.with_name(f"replaced-{path.name}")
    copy.write_text(path.read_text().replace(old, new))
    return copy


def _welch_p(a, b):
    """Welch's two-sided p-value by the textbook formula (Welch-Satterthwaite df)."""
    va, vb = np.var(a, ddof=1) / len(a), np.var(b, ddof=1) / len(b)
    t = (np.mean(b) - np.mean(a)) / np.sqrt(va + vb)
    df = (va + vb) ** 2 / (va**2 / (len(a) - 1) + vb**2 / (len(b) - 1))
    return 2 * student_t.sf(abs(t), df)


def test_spread_gives_each_cells_mean_sd_and_range_and_welchs_p(tmp_path):
    a_rates, b_rates = [0.60, 0.65, 0.70], [0.70, 0.72, 0.74, 0.80]
    a = _evals(tmp_path, "a", a_rates)
    b = _evals(tmp_path, "b", b_rates, novel=False)
    rows = replicate_summary({"shipped": a, "floored": b})
    # the novel object is in one set only; the box's NaN columns are skipped
    assert [(r.object, r.column) for r in rows] == [("box", "after_0"), ("box", "after_1"),
                                                     ("box", "combined_1")]
    combined = rows[2]
    assert combined.sets["shipped"][:4] == pytest.approx((0.65, 0.05, 0.60, 0.70))
    assert combined.sets["shipped"].values == tuple(a_rates) and combined.sets["floored"].n == 4
    assert combined.sets["floored"].sd == pytest.approx(np.std(b_rates, ddof=1))
    assert combined.difference == pytest.approx(np.mean(b_rates) - 0.65)
    assert combined.p == pytest.approx(_welch_p(a_rates, b_rates), rel=1e-10)
    assert 0.01 < combined.p < 0.2
    assert np.isnan(rows[0].p)  # after_0 is 0.4 in every folder: no spread, no test
    # after_1 rises by one point per replicate in both sets: same mean shift as the index
    assert rows[1].difference == pytest.approx(0.005)
    table = replicate_table(rows)
    assert "| box | combined_1 | 65.0 ± 5.0 [60.0–70.0] (3) |" in table
    assert f"| +9.0 | {combined.p:.3g} |" in table


def test_one_set_alone_and_bad_sets_are_refused_by_name(tmp_path, capsys):
    a = _evals(tmp_path, "a", [0.6, 0.7])
    rows = replicate_summary({"A": a})
    assert {r.object for r in rows} == {"box", "novel"}
    assert np.isnan(rows[0].difference) and "Welch" not in replicate_table(rows)
    one = replicate_table(replicate_summary({"A": a[:1], "B": a}))  # no sd of one, no test
    assert ("| box | combined_1 | 60.0 ± – [60.0–60.0] (1) | 65.0 ± 7.1 [60.0–70.0] (2) | +5.0 "
            "| – |") in one
    png = tmp_path / "spread.png"
    assert main(["regrasp", "spread", *map(str, a), "--labels", "distillations",
                 "--columns", "combined_1", "--plot", str(png)]) == 0
    out = capsys.readouterr().out
    assert "| novel | combined_1 | 65.0 ± 7.1 [60.0–70.0] (2) |" in out and "after_0" not in out
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    (tmp_path / "empty").mkdir()
    with pytest.raises(SystemExit, match=r"no evaluation rows .* in .*empty"):
        main(["regrasp", "spread", str(a[0]), "--vs", str(tmp_path / "empty")])
    with pytest.raises(SystemExit, match="--labels: 1 given for 2 sets"):
        main(["regrasp", "spread", str(a[0]), "--vs", str(a[1]), "--labels", "x"])
    with pytest.raises(SystemExit, match="name the same set twice"):
        main(["regrasp", "spread", str(a[0]), "--vs", str(a[1]), "--labels", "x", "x"])
    with pytest.raises(ValueError, match="at least one set"):
        replicate_summary({})


def test_each_later_set_is_compared_with_the_first(tmp_path, capsys):
    """Three sets: each of the later two gets its own difference from the first and its own
    Welch p (the same as that pair's alone), and the CLI's repeated --vs gives them."""
    a_rates, b_rates, c_rates = [0.60, 0.65, 0.70], [0.70, 0.72, 0.74], [0.50, 0.52, 0.57]
    a, b, c = (_evals(tmp_path, k, r) for k, r in zip("abc", [a_rates, b_rates, c_rates],
                                                                  strict=True))
    rows = replicate_summary({"A": a, "B": b, "C": c})
    combined = next(r for r in rows if (r.object, r.column) == ("box", "combined_1"))
    assert combined.versus["B"] == pytest.approx((0.07, _welch_p(a_rates, b_rates)))
    assert combined.versus["C"] == pytest.approx((np.mean(c_rates) - 0.65,
                                                  _welch_p(a_rates, c_rates)))
    pair = next(r for r in replicate_summary({"A": a, "C": c}) if r.column == "combined_1")
    assert pair.p == pytest.approx(combined.versus["C"][1])
    assert np.isnan(combined.p)  # of three sets, no single difference
    assert main(["regrasp", "spread", *map(str, a), "--vs", *map(str, b), "--vs",
                 *map(str, c), "--columns", "combined_1"]) == 0
    out = capsys.readouterr().out
    assert "| B − A | Welch p | C − A | Welch p |" in out
    assert f"| +7.0 | {combined.versus['B'][1]:.3g} | -12.0 |" in out


def test_replicate_distils_each_seed_as_distill_does_and_a_rerun_resumes(tmp_path, capsys):
    """Two distillation seeds of a privileged (undo) teacher on synthetic grasps, each
    evaluated on the same two real box grasps (combined column only)."""
    _write(tmp_path / "cylinder", _with_errors(_synthetic(n=80, seed=0),
                                               np.random.default_rng(1)))
    run_yaml = tmp_path / "run.yaml"
    run_yaml.write_text(yaml.safe_dump({
        "features": {"atoms": 20, "ksvd_iterations": 3, "training_patches": 2000},
        "antisymmetric_share": 0.0, "objects": {"box": {"mass": 0.4}},
        "distill": {"hidden": 3, "iterations": 200, "patience": 100, "lm_max_nfev": 5,
                    "training_objects": ["cylinder"], "targets": "undo"}}))
    out = tmp_path / "rep"
    base = ["regrasp", "--config", str(run_yaml)]
    cmd = [*base, "replicate", "--data-root", str(tmp_path), "--seeds", "0", "1",
           "--objects", "box", "--grasps", "2", "--out", str(out)]
    assert main(cmd) == 0
    assert main([*base, "distill", "--data-root", str(tmp_path), "--seed", "1",
                 "--out", str(tmp_path / "one.pt")]) == 0
    nets = [torch.load(f, weights_only=True)["net"] for f in (
        out / "seed-0" / "combined.pt", out / "seed-1" / "combined.pt", tmp_path / "one.pt")]
    assert all(torch.equal(nets[1][k], nets[2][k]) for k in nets[2])  # distill --seed 1's
    assert not torch.equal(nets[0]["W1"], nets[1]["W1"])
    rates = [float(read_rows(out / f"seed-{s}" / "eval")[0]["combined_1"]) for s in (0, 1)]
    assert f"| box | combined_1 | {100 * np.mean(rates):.1f} ± " in (out / "spread.md").read_text()
    stamps = [(out / f"seed-{s}" / "eval" / "grasps" / "box.csv").stat().st_mtime_ns
              for s in (0, 1)]
    capsys.readouterr()
    assert main(cmd) == 0  # both seeds' nets and evaluations read back
    printed = capsys.readouterr().out
    assert printed.count("box: kept from") == 2 and printed.count("combined.pt") == 2
    assert stamps == [(out / f"seed-{s}" / "eval" / "grasps" / "box.csv").stat().st_mtime_ns
                      for s in (0, 1)]
    with pytest.raises(SystemExit, match=r"--seeds: \[3, 3\] repeat a seed"):
        main([*base, "replicate", "--seeds", "3", "3", "--out", str(out)])
    with pytest.raises(SystemExit, match="--vs: no evaluation rows"):
        main([*cmd, "--vs", str(tmp_path / "cylinder")])
    with pytest.raises(SystemExit, match=r"--transfer-data: expected OBJECT=FOLDER"):
        main([*base, "replicate", "--seeds", "5", "--transfer-data", "box", "--out", str(out)])
    assert not (out / "seed-5").exists()


def test_replicate_teacher_trains_each_seed_as_train_does_and_a_rerun_resumes(tmp_path, capsys):
    """Two training draws of a one-update cylinder teacher on 24 real grasps, each evaluated
    on the same two real grasps (individual columns)."""
    run_yaml = tmp_path / "run.yaml"
    run_yaml.write_text(yaml.safe_dump({
        "features": {"atoms": 20, "ksvd_iterations": 3, "training_patches": 2000},
        "antisymmetric_share": 0.0,
        "reps": {"updates": 1, "samples_per_update": 4, "exploration": "action"}}))
    base = ["regrasp", "--config", str(run_yaml)]
    data, out = tmp_path / "cylinder", tmp_path / "draws"
    with pytest.raises(SystemExit, match=f"--data: no data set in {data}; collect it first"):
        main([*base, "replicate-teacher", "--object", "cylinder", "--data", str(data),
              "--seeds", "0", "--out", str(out)])
    assert not out.exists()
    assert main([*base, "collect", "--object", "cylinder", "--grasps", "24", "--out",
                 str(data)]) == 0
    cmd = [*base, "replicate-teacher", "--object", "cylinder", "--data", str(data), "--seeds",
           "0", "1", "--grasps", "2", "--out", str(out)]
    assert main(cmd) == 0
    assert main([*base, "train", "--object", "cylinder", "--data", str(data), "--seed", "1",
                 "--out", str(tmp_path / "one")]) == 0
    files = [torch.load(f, weights_only=True) for f in (
        out / "seed-0" / "cylinder.pt", out / "seed-1" / "cylinder.pt",
        tmp_path / "one" / "cylinder.pt")]
    assert [f["seed"] for f in files] == [0, 1, 1]
    weights = [f["mean"].numpy() for f in files]
    np.testing.assert_array_equal(weights[1], weights[2])  # train --seed 1's draw
    assert not np.array_equal(weights[0], weights[1])
    rows = [read_rows(out / f"seed-{s}" / "eval")[0] for s in (0, 1)]
    spread = (out / "spread.md").read_text()
    for column in ("after_1", "after_2", "after_3"):
        mean = 100 * np.mean([float(r[column]) for r in rows])
        assert f"| cylinder | {column} | {mean:.1f} ± " in spread
    assert "combined_1" not in spread
    stamps = [(out / f"seed-{s}" / "eval" / "grasps" / "cylinder.csv").stat().st_mtime_ns
              for s in (0, 1)]
    capsys.readouterr()
    assert main(cmd) == 0  # both draws and their evaluations read back
    printed = capsys.readouterr().out
    assert printed.count("cylinder: kept from") == 2
    assert "seed 0: kept" in printed and "seed 1: kept" in printed and "training" not in printed
    assert stamps == [(out / f"seed-{s}" / "eval" / "grasps" / "cylinder.csv").stat().st_mtime_ns
                      for s in (0, 1)]
    longer = _replaced(run_yaml, "updates: 1", "updates: 2")
    with pytest.raises(SystemExit, match=r"seed-0/cylinder.pt was trained with updates 1 \(the "
                                         r"config's: 2\): give this config another --out"):
        main(["regrasp", "--config", str(longer), *cmd[3:]])
    # --from: seed 1's finished search goes on to 2 updates, as a 2-update training gives
    source = (out / "seed-1" / "cylinder.pt").read_bytes()
    go_on = ["regrasp", "--config", str(longer), *cmd[3:-7], "--seeds", "1", "--grasps", "2",
             "--from", str(out)]
    assert main([*go_on, "--out", str(tmp_path / "more")]) == 0
    printed = capsys.readouterr().out  # one update spent, not two
    assert "seed 1: continuing" in printed and "update 1/2" not in printed
    assert "cylinder: update 2/2" in printed
    assert main(["regrasp", "--config", str(longer), "train", "--object", "cylinder", "--data",
                 str(data), "--seed", "1", "--out", str(tmp_path / "two")]) == 0
    went_on, straight = (torch.load(f / "cylinder.pt", weights_only=True)
                         for f in (tmp_path / "more" / "seed-1", tmp_path / "two"))
    assert went_on["curve"] == straight["curve"] and len(straight["curve"]) == 2
    assert went_on["curve"][0] == files[1]["curve"][0]
    np.testing.assert_array_equal(went_on["mean"].numpy(), straight["mean"].numpy())
    assert (out / "seed-1" / "cylinder.pt").read_bytes() == source
    refusals = {
        r"holds 1 REPS updates and the run 1: give --updates more than 1": [*cmd[:3], *go_on[3:]],
        r"seed-1 holds no finished cylinder search": [*go_on[:-2], "--from", str(tmp_path)],
        r"seed-1/cylinder.pt was trained with samples_per_update 4 \(the config's: 5\)": [
            "regrasp", "--config", str(_replaced(longer, "samples_per_update: 4",
                                                 "samples_per_update: 5")), *go_on[3:]]}
    for message, args in refusals.items():
        with pytest.raises(SystemExit, match=f"--from: .*{message}"):
            main([*args, "--out", str(tmp_path / "refused")])
    assert not (tmp_path / "refused").exists()
    with pytest.raises(SystemExit, match=r"--seeds: \[2, 2\] repeat a seed"):
        main([*cmd[:-5], "--seeds", "2", "2", "--out", str(out)])
    assert not (out / "seed-2").exists()
