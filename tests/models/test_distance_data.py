import dataclasses
import multiprocessing
import queue

import numpy as np
import pytest

from envs.config import CameraConfig, ConditionConfig
from envs.grasp_posture import grasp_posture
from envs.world import GraspWorld
from pipelines.pretrain import data as distance_data
from pipelines.pretrain.data import (
    DistanceDataConfig,
    dataset_dir,
    generate_distance_dataset,
    make_world,
    render_chunk,
)

CAMERA = CameraConfig(width=48, height=48)
CONFIG = DistanceDataConfig(images=16, chunk_size=8, camera=CAMERA, seed=5)


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    return generate_distance_dataset(CONFIG, root=tmp_path_factory.mktemp("a"), progress=False)


def assert_same(a, b):
    for name, x, y in zip(a._fields, a, b, strict=True):
        assert np.array_equal(x, y), name


def test_shapes_and_ranges(dataset):
    assert dataset.images.shape == (16, 48, 48, 3) and dataset.images.dtype == np.uint8
    assert dataset.labels.shape == (16, 18)
    assert dataset.joints.shape == (16, 7)
    assert np.all(np.abs(dataset.poses[:, :2] - CONFIG.object_center) <= CONFIG.object_spread)
    # the gripper points sit above the table
    assert dataset.labels[:, 2:9:3].min() > CONFIG.world_config().table_top


def assert_labels_are_the_worlds(config, dataset, indices):
    """Samples ``indices`` are labelled with the world's gripper points and grasp posture."""
    world = GraspWorld(config.world_config(), [ConditionConfig(name) for name in config.pool])
    try:
        for i in indices:
            world.robot.reset_joints(dataset.joints[i])
            np.testing.assert_allclose(dataset.labels[i, :9], world.eef_points(), atol=1e-12)
            obj = world.conditions[dataset.objects[i]].obj
            x, y, yaw = dataset.poses[i]
            posture = grasp_posture(np.array([x, y]), yaw, 2.0 * float(obj.half_extents[2]),
                                    obj.primitive, world.config.table_top)
            np.testing.assert_allclose(dataset.labels[i, 9:], posture, atol=1e-12)
    finally:
        world.close()


def test_labels_are_the_worlds_gripper_and_grasp_points(dataset):
    assert_labels_are_the_worlds(CONFIG, dataset, (0, 9, 15))


def test_images_and_objects_vary(dataset):
    assert len({image.tobytes() for image in dataset.images}) == 16
    assert len(np.unique(dataset.objects)) > 1


def test_same_seed_same_data_and_resume_equals_uninterrupted(dataset, tmp_path, monkeypatch):
    folder = dataset_dir(CONFIG, tmp_path)
    assert_same(generate_distance_dataset(CONFIG, root=tmp_path, progress=False), dataset)
    # a run killed after chunk 0: only chunk 0 is on disk; the resumed run makes chunk 1 only
    (folder / "chunk-0001.npz").unlink()
    made = []
    def counting(config, index, world, rendered=None):
        made.append(index)
        return render_chunk(config, index, world, rendered)

    monkeypatch.setattr(distance_data, "render_chunk", counting)
    assert_same(generate_distance_dataset(CONFIG, root=tmp_path, progress=False), dataset)
    assert made == [1]
    assert sorted(p.name for p in folder.iterdir()) == ["chunk-0000.npz", "chunk-0001.npz"]


def test_two_workers_render_the_same_data_set(dataset, tmp_path):
    assert_same(generate_distance_dataset(CONFIG, root=tmp_path, progress=False, workers=2),
                dataset)


def test_a_worker_renders_the_chunks_it_claims_and_reports_its_errors(dataset):
    ctx = multiprocessing.get_context("spawn")
    counter, results = ctx.Value("i", 1), queue.Queue()  # chunk 0 claimed by another process
    distance_data._worker(CONFIG, [0, 1], counter, results)
    kind, (index, chunk) = results.get_nowait()
    assert kind == "chunk" and index == 1 and results.empty() and counter.value == 2
    assert_same(chunk, distance_data.DistanceDataset(*(field[8:] for field in dataset)))
    bad = dataclasses.replace(CONFIG, objects=("no_such_object",))
    distance_data._worker(bad, [0], ctx.Value("i", 0), results)
    with pytest.raises(RuntimeError, match="(?s)worker process failed:.*no_such_object"):
        distance_data._received(results.get_nowait(), None)


def test_a_chunk_does_not_depend_on_what_the_world_rendered_before(dataset):
    world = make_world(CONFIG)
    try:
        again = render_chunk(CONFIG, 1, world)
        assert_same(render_chunk(CONFIG, 0, world), distance_data.DistanceDataset(
            *(field[:8] for field in dataset)))
        assert_same(again, distance_data.DistanceDataset(*(field[8:] for field in dataset)))
    finally:
        world.close()


def test_another_seed_gives_other_data(dataset, tmp_path):
    other = DistanceDataConfig(images=8, chunk_size=8, camera=CAMERA, seed=6)
    assert dataset_dir(other, tmp_path) != dataset_dir(CONFIG, tmp_path)
    data = generate_distance_dataset(other, root=tmp_path, progress=False)
    assert not np.array_equal(data.labels, dataset.labels[:8])


def _object_colors(config: DistanceDataConfig, dataset) -> np.ndarray:
    """Mean RGB of the object's pixels in each image (the pixels hiding the object changes)."""
    world = make_world(config)
    colors = []
    try:
        for i in range(len(dataset.images)):
            x, y, yaw = dataset.poses[i]
            world.set_condition(0, ConditionConfig(config.objects[0], position=(x, y), yaw=yaw))
            world.reset(0)
            world.robot.reset_joints(dataset.joints[i])
            mask = np.any(world.render(hide_object=True) != dataset.images[i], axis=2)
            assert mask.sum() >= 10, f"image {i}: the object covers {mask.sum()} pixels"
            colors.append(dataset.images[i][mask].mean(axis=0))
    finally:
        world.close()
    return np.array(colors)


@pytest.mark.parametrize("mode", ["own", "random"])
def test_object_colors_are_the_objects_own_or_random(tmp_path, mode):
    config = DistanceDataConfig(images=6, chunk_size=6, camera=CAMERA, objects=("cube",),
                                object_colors=mode)
    dataset = generate_distance_dataset(config, root=tmp_path, progress=False)
    spread = _object_colors(config, dataset).std(axis=0).max()
    if mode == "own":  # shading only
        assert spread < 15, spread
    else:
        assert spread > 40, spread


def test_object_sizes_follow_the_scale_range(tmp_path):
    config = DistanceDataConfig(images=8, chunk_size=8, camera=CAMERA, objects=("cube",),
                                object_scale=(0.7, 1.3), object_colors="own")
    dataset = generate_distance_dataset(config, root=tmp_path, progress=False)
    top = config.world_config().table_top
    heights = 2 * (dataset.labels[:, 11] - top)  # a cube's top grasp closes at half height
    scales = heights / config.world_config().object_size
    assert scales.min() >= 0.7 - 1e-9 and scales.max() <= 1.3 + 1e-9
    assert scales.max() - scales.min() > 0.2
    np.testing.assert_allclose(scales, np.round(scales / 0.05) * 0.05, atol=1e-9)


def test_random_shapes_join_the_images_with_their_postures(tmp_path, monkeypatch):
    """With random shapes, the chosen share of images shows them, each labelled with the
    planner's posture of the shape (as any user URDF's)."""
    monkeypatch.setenv("GPS_GRASP_CACHE", str(tmp_path))
    config = DistanceDataConfig(images=8, chunk_size=8, camera=CAMERA, seed=5,
                                random_shapes=3, random_shape_share=1.0)
    assert config.pool[:3] == config.objects and len(config.pool) == 6
    data = generate_distance_dataset(config, root=tmp_path, progress=False)
    assert np.all(data.objects >= 3)
    assert_labels_are_the_worlds(config, data, range(8))
    with pytest.raises(ValueError, match="random_shape"):
        DistanceDataConfig(random_shapes=2, random_shape_share=1.5)
