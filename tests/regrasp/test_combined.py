"""The combined policy's transfer set: which grasps it is built from (seed 000 §3.3)."""

import dataclasses

import numpy as np
import pytest
from test_predictor import _synthetic

from regrasp.combined import (
    GENERAL,
    distill,
    load_combined,
    save_combined,
    teacher_key,
    transfer_set,
)
from regrasp.config import DistillConfig, RegraspConfig
from regrasp.data import GraspDataset
from regrasp.model import GraspModel
from regrasp.policy import LinearRegraspPolicy
from regrasp.probe import undo_adjustment
from regrasp.sthmp import STHMPConfig
from regrasp.train import TrainedObject

_CFG = STHMPConfig(atoms=20, ksvd_iterations=3, training_patches=2000)


def _write(folder, data: GraspDataset) -> None:
    folder.mkdir()
    np.savez(folder / "chunk-00000.npz", **data._asdict())


def _with_errors(data: GraspDataset, rng: np.random.Generator) -> GraspDataset:
    """The grasps with random errors (1 cm, 0.2 rad std), so that their undo is not zero."""
    return data._replace(offset=rng.normal(0, [0.01] * 3 + [0.2] * 3, (len(data.offset), 6)))


def test_transfer_data_takes_the_failed_grasps_of_the_named_collection(tmp_path):
    small, big = _synthetic(n=60, seed=0), _synthetic(n=150, seed=1)
    _write(tmp_path / "cylinder", small)
    _write(tmp_path / "cylinder-more", big)
    rng = np.random.default_rng(0)
    teacher = LinearRegraspPolicy(rng.normal(0, 0.01, 30), np.eye(6) * 1e-6, "action")
    model = GraspModel.fit(small, _CFG, components=20)
    trained = {"cylinder": TrainedObject("cylinder", model, teacher, [], 0.0)}
    fast = DistillConfig(hidden=2, iterations=200, patience=100, lm_max_nfev=5,
                         training_objects=("cylinder",))
    config = RegraspConfig(features=_CFG, antisymmetric_share=0.0, distill=fast)
    own = distill(trained, tmp_path, config)
    assert own.report["examples"] == (~small.success).sum()
    more = distill(trained, tmp_path, dataclasses.replace(config, distill=dataclasses.replace(
        fast, transfer_data={"cylinder": "cylinder-more"})))
    assert more.report["examples"] == (~big.success).sum() != (~small.success).sum()
    # the general model is still the training data set's: the same features either way
    X = own.model.descriptors(big.tactile[:5])
    np.testing.assert_array_equal(more.model.phi(X), own.model.phi(X))


def test_distill_seed_redraws_the_split_and_the_net_and_nothing_else(tmp_path):
    _write(tmp_path / "cylinder", _with_errors(_synthetic(n=80, seed=0),
                                               np.random.default_rng(1)))
    fast = DistillConfig(hidden=3, iterations=200, patience=100, lm_max_nfev=5,
                         training_objects=("cylinder",), targets="undo")
    config = RegraspConfig(features=_CFG, antisymmetric_share=0.0, distill=fast, seed=2)

    def with_seed(seed):
        return distill({}, tmp_path, dataclasses.replace(
            config, distill=dataclasses.replace(fast, seed=seed)))

    run, same, other = with_seed(None), with_seed(2), with_seed(7)
    assert run.report["seed"] == same.report["seed"] == 2 and other.report["seed"] == 7
    np.testing.assert_array_equal(run.net.W1, same.net.W1)  # None: the run's seed
    assert not np.allclose(run.net.W1, other.net.W1)
    assert run.report["adam_test_mse"] != other.report["adam_test_mse"]  # another test part
    # the general grasp model (the run's seed draws its dictionary) is untouched
    X = run.model.descriptors(_synthetic(n=5, seed=9).tactile)
    np.testing.assert_array_equal(other.model.phi(X), run.model.phi(X))


def test_an_ensemble_is_the_mean_of_its_members_distillations(tmp_path):
    _write(tmp_path / "cylinder", _with_errors(_synthetic(n=80, seed=0),
                                               np.random.default_rng(1)))
    fast = DistillConfig(hidden=3, iterations=200, patience=100, lm_max_nfev=5,
                         training_objects=("cylinder",), targets="undo", seed=4)
    config = RegraspConfig(features=_CFG, antisymmetric_share=0.0, distill=fast)
    members = [distill({}, tmp_path, dataclasses.replace(
        config, distill=dataclasses.replace(fast, seed=s))) for s in (4, 5, 6)]
    ensemble = distill({}, tmp_path, dataclasses.replace(
        config, distill=dataclasses.replace(fast, ensemble=3)))
    X = ensemble.model.phi(ensemble.model.descriptors(_synthetic(n=7, seed=9).tactile))
    outputs = [m.net(X) for m in members]
    np.testing.assert_allclose(ensemble.net(X), np.mean(outputs, axis=0), atol=1e-12)
    assert min(np.abs(ensemble.net(X) - o).max() for o in outputs) > 1e-3  # not one member
    assert ensemble.net.W1.shape[0] == 9 and ensemble.report["ensemble"] == 3
    assert ensemble.report["adam_test_mse"] == pytest.approx(
        np.mean([m.report["adam_test_mse"] for m in members]))
    with pytest.raises(ValueError, match="distill.ensemble must be >= 1"):
        DistillConfig(ensemble=0)


def test_transfer_data_for_an_object_not_distilled_is_refused_by_name():
    with pytest.raises(ValueError, match=r"distill.transfer_data names \['novel'\]"):
        DistillConfig(transfer_data={"novel": "novel-big"})


def test_undo_targets_are_the_exact_undo_and_mixed_ones_keep_the_teachers_others(tmp_path):
    rng = np.random.default_rng(3)
    data = {}
    for name, seed in (("cylinder", 0), ("box", 2)):
        data[name] = _with_errors(_synthetic(n=60, seed=seed), rng)
        _write(tmp_path / name, data[name])
    fast = DistillConfig(hidden=2, iterations=200, patience=100, lm_max_nfev=5,
                         training_objects=("cylinder", "box"), targets="undo")
    config = RegraspConfig(features=_CFG, antisymmetric_share=0.0, distill=fast)
    combined = distill({}, tmp_path, config)
    X, Y = transfer_set({}, data, combined.model, targets="undo")
    failed = np.concatenate([d.offset[~d.success] for d in data.values()])
    assert combined.report["examples"] == len(X) == len(failed)
    np.testing.assert_allclose(Y, undo_adjustment(failed))  # failed grasps only, in order
    _, moves = transfer_set({}, data, combined.model, targets="undo", undo_dims=(0, 2))
    np.testing.assert_allclose(moves[:, [0, 2]], Y[:, [0, 2]])
    assert not moves[:, [1, 3, 4, 5]].any() and Y[:, [1, 3, 4, 5]].all()
    xz = distill({}, tmp_path, dataclasses.replace(config, distill=dataclasses.replace(
        fast, undo_components=("x", "z"))))
    out = xz.correction({GENERAL: X})
    assert out[:, [0, 2]].std(axis=0).min() > 0 and not out[:, [1, 3, 4, 5]].any()
    teachers = dataclasses.replace(config, distill=dataclasses.replace(fast, targets="teachers"))
    with pytest.raises(ValueError, match=r"needs the trained policies of \['cylinder', 'box'\]"):
        distill({}, tmp_path, teachers)
    # mixed: the undo's translations, each object's own teacher's turns
    trained = {n: TrainedObject(n, combined.model, LinearRegraspPolicy(
        rng.normal(0, 0.1, 30), np.eye(6) * 1e-6, "action"), [], 0.0) for n in data}
    _, mixed = transfer_set(trained, data, combined.model, targets="mixed",
                            undo_dims=(0, 1, 2))
    box = slice(int((~data["cylinder"].success).sum()), None)
    taught = trained["box"].correction(combined.model.encode(
        data["box"].tactile[~data["box"].success])[1])
    np.testing.assert_allclose(mixed[:, :3], Y[:, :3])
    np.testing.assert_allclose(mixed[box, 3:], taught[:, 3:])
    assert not np.allclose(taught[:, 3:], Y[box, 3:])


def test_distill_targets_are_checked_by_name():
    with pytest.raises(ValueError, match=r"distill.targets must be one of .*'oracle'"):
        DistillConfig(targets="oracle")
    with pytest.raises(ValueError, match=r"distill.undo_components: \['spin'\] given"):
        DistillConfig(undo_components=("x", "spin"))
    with pytest.raises(ValueError, match="distill.teacher_inputs reads the teachers"):
        DistillConfig(targets="undo", teacher_inputs=True)


def test_teacher_inputs_are_each_teachers_own_features_and_survive_a_round_trip(tmp_path):
    data = {"cylinder": _synthetic(n=60, seed=0), "box": _synthetic(n=60, seed=2)}
    rng = np.random.default_rng(0)
    trained = {}
    for name, d in data.items():
        _write(tmp_path / name, d)
        teacher = LinearRegraspPolicy(rng.normal(0, 0.01, 30), np.eye(6) * 1e-6, "action")
        trained[name] = TrainedObject(name, GraspModel.fit(d, _CFG, components=20, seed=1 + len(
            trained)), teacher, [], 0.0)
    fast = DistillConfig(hidden=2, iterations=200, patience=100, lm_max_nfev=5,
                         training_objects=("cylinder", "box"), teacher_inputs=True)
    config = RegraspConfig(features=_CFG, antisymmetric_share=0.0, distill=fast)
    combined = distill(trained, tmp_path, config)
    assert list(combined.models()) == [GENERAL, teacher_key("cylinder"), teacher_key("box")]
    X, Y = transfer_set(trained, data, combined.model, teacher_components=5)
    assert X.shape[1] == combined.net.W1.shape[1] == 20 + 2 * 5
    failed_box = data["box"].tactile[~data["box"].success]
    box_rows = slice(int((~data["cylinder"].success).sum()), None)
    own = trained["box"].model.encode(failed_box)[1]
    np.testing.assert_array_equal(X[box_rows, 25:30], own[:, :5])  # the box teacher's inputs
    np.testing.assert_array_equal(X[box_rows, 20:25],
                                  trained["cylinder"].model.encode(failed_box)[1][:, :5])
    np.testing.assert_allclose(Y[box_rows], trained["box"].correction(own))
    save_combined(combined, tmp_path / "combined.pt")
    again = load_combined(tmp_path / "combined.pt", config)
    phi = {k: m.encode(failed_box)[1] for k, m in again.models().items()}
    np.testing.assert_allclose(again.correction(phi), combined.net(X[box_rows]), atol=1e-12)


@pytest.mark.parametrize("flags, message", [
    (["--transfer-data", "box"], r"--transfer-data: expected OBJECT=FOLDER, got \['box'\]"),
    (["--transfer-data", "novel=big"], r"distill.transfer_data names \['novel'\]"),
    (["--ensemble", "0"], r"distill.ensemble must be >= 1"),
])
def test_bad_distill_flags_exit_naming_the_flag_before_anything_is_read(tmp_path, flags,
                                                                        message):
    from gps_cli.main import main
    with pytest.raises(SystemExit, match=message):
        main(["regrasp", "distill", "--targets", "undo", "--data-root", str(tmp_path),
              "--out", str(tmp_path / "combined.pt"), *flags])
    assert not list(tmp_path.iterdir())


def test_a_student_and_a_teacher_that_read_other_modalities_see_their_own(tmp_path):
    from regrasp.model import modality_frames

    data = {"cylinder": _with_errors(_synthetic(n=60, seed=0), np.random.default_rng(1))}
    _write(tmp_path / "cylinder", data["cylinder"])
    d, failed = data["cylinder"], ~data["cylinder"].success
    model = GraspModel.fit(d, _CFG, components=20, modalities=("fingers",),
                           modality_components=3)
    teacher = LinearRegraspPolicy(np.random.default_rng(0).normal(0, 0.01, 6 * 8),
                                  np.eye(6) * 1e-6, "action")
    trained = {"cylinder": TrainedObject("cylinder", model, teacher, [], 0.0)}
    fast = DistillConfig(hidden=2, iterations=200, patience=100, lm_max_nfev=5,
                         training_objects=("cylinder",), modalities=("wrench",),
                         modality_components=2)
    config = RegraspConfig(features=_CFG, antisymmetric_share=0.0, distill=fast)
    combined = distill(trained, tmp_path, config)
    assert combined.net.W1.shape[1] == 20 + 2
    X, Y = transfer_set(trained, data, combined.model)
    others = modality_frames(d, failed)
    np.testing.assert_array_equal(X[:, 20:], combined.model.others(others))  # the wrench's
    own = model.encode(d.tactile[failed], others=others)[1]
    np.testing.assert_allclose(Y, model.policy_inputs(own, 5) @ teacher.W.T)  # the fingers'
    still = {"fingers": np.zeros_like(others["fingers"]), "wrench": others["wrench"]}
    assert not np.allclose(Y, trained["cylinder"].correction(
        model.encode(d.tactile[failed], others=still)[1]))
    save_combined(combined, tmp_path / "combined.pt")
    again = load_combined(tmp_path / "combined.pt", config)
    np.testing.assert_allclose(again.correct(d.tactile[failed], others), combined.net(X),
                               atol=1e-12)
    with pytest.raises(ValueError, match=r"distill.modalities: \['orientation'\] not among"):
        DistillConfig(modalities=("orientation",))
