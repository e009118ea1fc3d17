"""Per-grasp local search (GPS's local policies): which target it keeps, real grasps, resume."""

import dataclasses
import json

import numpy as np
import pytest
from test_predictor import _synthetic

from regrasp.combined import distill, transfer_set
from regrasp.config import DistillConfig, ObjectSettings, RegraspConfig, SearchConfig
from regrasp.model import GraspModel
from regrasp.probe import undo_adjustment
from regrasp.search import SearchResult, load_search, merge_searches, search_object, search_targets
from regrasp.sthmp import STHMPConfig

_CFG = STHMPConfig(atoms=20, ksvd_iterations=3, training_patches=2000)


def test_the_target_is_the_best_reward_nearest_the_prior_in_std_units():
    std = (0.01, 0.01, 0.01, 0.1, 0.1, 1.0)
    prior = np.zeros(6)
    near_in_metres = prior + [0.02, 0, 0, 0, 0, 0]  # 2 std away
    near_in_std = prior + [0, 0, 0, 0, 0, 0.5]  # 0.5 std away, though 0.5 rad
    candidates = np.array([[prior, near_in_metres, near_in_std, prior + 0.3],
                           [prior + 0.01, prior, prior, prior],
                           [prior, near_in_std, near_in_metres, prior]])
    reward = np.array([[0.0, 1.0, 1.0, 0.5],   # two holds: the one nearer in std units
                       [0.0, 0.0, 0.0, 0.0],   # nothing scored: the prior
                       [1.0, 1.0, 1.0, 0.0]])  # the prior holds: the prior
    target = search_targets(SearchResult(np.zeros((3, 6)), candidates, reward), std)
    np.testing.assert_array_equal(target, [near_in_std, prior + 0.01, prior])
    # centred on a student's corrections instead: of the tries paid alike, the nearest to it
    student = np.stack([near_in_metres, prior, near_in_std])
    target = search_targets(SearchResult(np.zeros((3, 6)), candidates, reward), std, student)
    np.testing.assert_array_equal(target, [near_in_metres, prior, near_in_std])
    # a 0.5 (predicted stable, dropped) beats a 0 but not a 1
    reward[0] = [0.0, 0.5, 0.0, 0.0]
    target = search_targets(SearchResult(np.zeros((3, 6)), candidates, reward), std)
    np.testing.assert_array_equal(target[0], near_in_metres)


def test_merged_searches_pay_every_try_and_centre_on_the_first_prior():
    std = (0.01,) * 3 + (0.1,) * 3
    grasps = np.zeros((2, 6))
    teacher, student = np.zeros(6), np.full(6, 0.05)
    first = SearchResult(grasps, np.array([[teacher, teacher + 0.2]] * 2),
                         np.array([[0.5, 0.0], [1.0, 0.0]]))
    second = SearchResult(grasps, np.array([[student, student + 0.01]] * 2),
                          np.array([[0.0, 1.0], [0.0, 1.0]]))
    merged = merge_searches([first, second])
    assert merged.candidates.shape == (2, 4, 6)
    np.testing.assert_array_equal(merged.candidates[:, 0], [teacher] * 2)  # first prior first
    # grasp 0: only the second search held; grasp 1: both did, the one nearer the teacher wins
    np.testing.assert_array_equal(search_targets(merged, std), [student + 0.01, teacher])
    with pytest.raises(ValueError, match="cover different grasps"):
        merge_searches([first, second._replace(offset=grasps + 0.01)])
    with pytest.raises(ValueError, match="at least one"):
        merge_searches([])


def _always_stable_model(rng: np.random.Generator) -> GraspModel:
    D = rng.normal(size=(16, 20))
    D /= np.linalg.norm(D, axis=0)
    dim = 2 * 20 * 14 * 31
    return GraspModel(_CFG, D, np.zeros(dim), 1.0, np.zeros(dim), np.eye(3, dim), np.zeros(3))


def test_search_pays_real_grasps_and_resumes_only_its_own_search(tmp_path):
    # two box grasps that fail (1.2-1.5 cm off centre); the first's prior undoes its error
    offsets = np.array([[0.012, 0, 0, 0, 0, 0.6], [0.015, 0, 0, 0, 0, 0]])
    prior = np.stack([undo_adjustment(offsets[:1])[0], np.zeros(6)])
    config = RegraspConfig(objects={"box": ObjectSettings(mass=0.4)},
                           search=SearchConfig(samples=2, std=(1e-4,) * 3 + (1e-3,) * 3, chunk=1))
    general = _always_stable_model(np.random.default_rng(0))
    result = search_object("box", offsets, prior, general, config, tmp_path / "box")
    np.testing.assert_array_equal(result.offset, offsets)
    np.testing.assert_array_equal(result.candidates[:, 0], prior)  # the prior is tried first
    assert not np.array_equal(result.candidates[:, 1], prior)
    # undone: held (1); the failed grasp re-run: called stable, dropped in the shaking (0.5)
    np.testing.assert_array_equal(result.reward[:, 0], [1.0, 0.5])
    first = (tmp_path / "box" / "chunk-00000.npz").stat().st_mtime_ns
    (tmp_path / "box" / "chunk-00001.npz").unlink()
    with pytest.raises(ValueError, match=r"chunks \[1\] missing"):
        load_search(tmp_path / "box", offsets)
    again = search_object("box", offsets, prior, general, config, tmp_path / "box")
    assert (tmp_path / "box" / "chunk-00000.npz").stat().st_mtime_ns == first  # kept
    for a, b in zip(again, result, strict=True):
        np.testing.assert_array_equal(a, b)  # chunk 1 re-made identically: seeded
    other = dataclasses.replace(config, search=dataclasses.replace(config.search, samples=3))
    with pytest.raises(ValueError, match="holds a different search"):
        search_object("box", offsets, prior, general, other, tmp_path / "box")
    with pytest.raises(ValueError, match="searched around other priors"):  # same label
        search_object("box", offsets, prior + 0.001, general, config, tmp_path / "box")
    with pytest.raises(ValueError, match="searched other grasps"):
        load_search(tmp_path / "box", offsets[::-1])


def test_distilling_search_targets_fits_the_kept_tries_not_the_priors(tmp_path):
    data = _synthetic(n=60, seed=0)
    data = data._replace(offset=np.random.default_rng(1).normal(0, 0.01, (60, 6)))
    (tmp_path / "cylinder").mkdir()
    np.savez(tmp_path / "cylinder" / "chunk-00000.npz", **data._asdict())
    fast = DistillConfig(hidden=2, iterations=200, patience=100, lm_max_nfev=100,
                         lm_patience=0, fitter="lm", training_objects=("cylinder",),
                         targets="search")
    config = RegraspConfig(features=_CFG, antisymmetric_share=0.0, distill=fast)
    with pytest.raises(FileNotFoundError, match="run `gps regrasp search` first"):
        distill({}, tmp_path, config)
    failed = data.offset[~data.success]
    n = len(failed)
    rng = np.random.default_rng(2)
    kept = np.array([0.02, -0.01, 0.01, 0.1, -0.1, 0.3])
    tries = np.stack([rng.normal(0, 0.01, (n, 6)),  # the priors: scored 0
                      kept + rng.normal(0, 0.001, (n, 6)),  # held
                      rng.normal(0, 0.01, (n, 6))], axis=1)  # dropped
    found = SearchResult(failed, tries, np.tile([0.0, 1.0, 0.5], (n, 1)))
    folder = tmp_path / "search" / "cylinder"  # the documented format, written by hand
    folder.mkdir(parents=True)
    (folder / "meta.json").write_text(json.dumps({"grasps": n, "chunk": 10}))
    for i in range(0, n, 10):
        np.savez(folder / f"chunk-{i // 10:05d}.npz",
                 **{k: v[i:i + 10] for k, v in found._asdict().items()})
    combined = distill({}, tmp_path, config)
    assert combined.report["examples"] == n
    X, Y = transfer_set({}, {"cylinder": data}, combined.model, targets="search",
                        searched={"cylinder": search_targets(load_search(folder, failed),
                                                             config.search.std)})
    np.testing.assert_array_equal(Y, tries[:, 1])  # every grasp's held try, in order
    out = combined.correction({"general": X}).mean(axis=0)
    # within 30 % of each kept component; a net fitted to the priors (mean 0) is 100 % off
    # (the 2-unit LM fit landed 20.6 % off on y in a fresh CI venv, under 20 % here)
    np.testing.assert_allclose(out, kept, rtol=0.3)


def test_search_config_is_checked_by_name():
    with pytest.raises(ValueError, match="search.samples must be >= 1"):
        SearchConfig(samples=0)
    with pytest.raises(ValueError, match="search.std must be 6 values"):
        SearchConfig(std=(0.01,) * 5)
    with pytest.raises(ValueError, match="distill.search_centre .* needs distill.targets: "
                       "search, got 'teachers'"):
        DistillConfig(search_centre="combined.pt")
    with pytest.raises(ValueError, match="distill.search_data: name one or more"):
        DistillConfig(search_data=())


def test_searching_an_object_that_is_not_distilled_exits_naming_it(tmp_path):
    from gps_cli.main import main
    with pytest.raises(SystemExit, match=r"--objects: \['novel'\] are not in"):
        main(["regrasp", "search", "--objects", "box", "novel", "--data-root", str(tmp_path)])
    assert not list(tmp_path.iterdir())
    two = tmp_path / "two.yaml"
    two.write_text("distill:\n  search_data: [search, search-2]\n")
    with pytest.raises(SystemExit, match=r"names \['search', 'search-2'\]; name the folder"):
        main(["regrasp", "--config", str(two), "search", "--data-root", str(tmp_path / "r")])
