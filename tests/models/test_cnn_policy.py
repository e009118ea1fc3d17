import numpy as np
import pytest
import torch

from models.cnn_policy import CNNPolicy, CNNPolicyConfig, flatten_observation
from models.conv import images_to_tensor
from models.distance_regressor import DistanceRegressor


def make_policy(seed: int = 0, **kwargs) -> CNNPolicy:
    torch.manual_seed(seed)
    return CNNPolicy(CNNPolicyConfig(**kwargs))


def random_batch(batch: int, size: int = 64, state_dim: int = 41, seed: int = 1):
    g = torch.Generator().manual_seed(seed)
    return torch.rand(batch, 3, size, size, generator=g), torch.randn(batch, state_dim, generator=g)


def test_output_and_feature_point_shapes():
    policy = make_policy()
    image, state = random_batch(5)
    assert policy(image, state).shape == (5, 7)
    points = policy.feature_points(image)
    assert points.shape == (5, 64)
    assert points.abs().max() <= 1.0


def test_state_dim_is_a_constructor_argument():
    policy = make_policy(state_dim=32, image_size=32, action_dim=3, fc_units=(16,))
    image, state = random_batch(2, size=32, state_dim=32)
    assert policy(image, state).shape == (2, 3)
    with pytest.raises(ValueError, match="state must be"):
        policy(image, torch.zeros(2, 41))


def test_forward_flat_matches_forward_on_the_documented_layout():
    policy = make_policy()
    image, state = random_batch(3)
    # the layout written out by hand: channel-major pixels (R rows, G rows, B rows), then state
    flat = np.concatenate([np.concatenate([image[b, c].numpy().ravel() for c in range(3)]
                                          + [state[b].numpy()]) for b in range(3)]).reshape(3, -1)
    obs = torch.as_tensor(flat)
    assert obs.shape == (3, policy.config.observation_dim) == (3, 3 * 64 * 64 + 41)
    torch.testing.assert_close(flatten_observation(image, state), obs, rtol=0, atol=0)
    torch.testing.assert_close(policy.forward_flat(obs), policy(image, state), rtol=0, atol=0)
    with pytest.raises(ValueError, match="flat observations"):
        policy.forward_flat(obs[:, :-1])


def test_load_conv_from_copies_the_regressor_trunk_exactly():
    torch.manual_seed(123)
    regressor = DistanceRegressor()
    with torch.no_grad():
        regressor.trunk.softmax.log_temperature.fill_(-0.3)
    policy = make_policy(seed=0)
    head_before = [p.clone() for p in policy.head.parameters()]
    image, _ = random_batch(4)
    assert not torch.equal(policy.feature_points(image), regressor.trunk(image))
    policy.load_conv_from(regressor)
    torch.testing.assert_close(policy.feature_points(image), regressor.trunk(image),
                               rtol=0, atol=0)
    for before, after in zip(head_before, policy.head.parameters(), strict=True):
        assert torch.equal(before, after)
    with pytest.raises(ValueError, match="shapes differ"):
        make_policy(filters=16).load_conv_from(regressor)
    with pytest.raises(ValueError, match="no ConvTrunk"):
        policy.load_conv_from(torch.nn.Linear(2, 2))


def test_state_normalization_is_applied_and_saved():
    policy = make_policy()
    image, state = random_batch(2)
    mean, std = torch.randn(41), torch.rand(41) + 0.5
    expected = policy(image, (state - mean) / std)
    policy.set_state_normalization(mean, std)
    torch.testing.assert_close(policy(image, state), expected)
    restored = make_policy(seed=5)
    restored.load_state_dict(policy.state_dict())
    torch.testing.assert_close(restored(image, state), expected)


def test_state_constant_in_the_data_has_no_effect():
    """A column that never varied (the posture's height over same-sized training objects)
    must not reach the layers amplified when it changes (a lower object at test time)."""
    policy = make_policy()
    image, state = random_batch(2)
    std = torch.rand(41) + 0.5
    std[34] = 0.0
    policy.set_state_normalization(torch.zeros(41), std)
    lower = state.clone()
    lower[:, 34] -= 0.005
    torch.testing.assert_close(policy(image, lower), policy(image, state), rtol=0, atol=0)
    lower[:, 33] -= 0.005
    assert not torch.equal(policy(image, lower), policy(image, state))


def test_images_to_tensor_converts_camera_frames():
    frames = np.random.default_rng(0).integers(0, 256, size=(2, 8, 6, 3), dtype=np.uint8)
    t = images_to_tensor(frames)
    assert t.shape == (2, 3, 8, 6) and t.dtype == torch.float32
    assert float(t[1, 2, 5, 4]) == pytest.approx(frames[1, 5, 4, 2] / 255.0)
    with pytest.raises(ValueError, match="uint8"):
        images_to_tensor(frames.astype(np.float32))


def test_same_seed_same_network():
    image, state = random_batch(2)
    assert torch.equal(make_policy(seed=7)(image, state), make_policy(seed=7)(image, state))


@pytest.mark.parametrize("outputs,rows", [(9, slice(0, 9)), (18, slice(9, 18))])
def test_object_head_starts_as_the_regressors_object_estimate(outputs, rows):
    torch.manual_seed(7)
    regressor = DistanceRegressor(output_dim=outputs)
    policy = make_policy(seed=1, object_points=True, eef_columns=(14, 23), posture_columns=(32, 41))
    policy.load_conv_from(regressor)
    policy.load_object_head_from(regressor, rows)
    image, state = random_batch(3)
    with torch.no_grad():
        expected = regressor.forward_normalized(image)[:, rows]
        torch.testing.assert_close(policy.object_head(policy.trunk(image)), expected)
    # the estimate reaches the torques: changing the object head changes the output
    before = policy(image, state).detach()
    with torch.no_grad():
        policy.object_head[2].bias.add_(1.0)
    assert not torch.allclose(policy(image, state), before)
    with pytest.raises(ValueError, match="no object head"):
        make_policy().load_object_head_from(regressor, rows)


@pytest.mark.parametrize("fc_feature_points", [True, False])
def test_without_fc_feature_points_the_image_acts_only_through_the_object_estimate(
        fc_feature_points):
    torch.manual_seed(0)
    net = CNNPolicy(CNNPolicyConfig(image_size=32, state_dim=41, object_points=True,
                                    eef_columns=(14, 23), posture_columns=(32, 41),
                                    fc_feature_points=fc_feature_points))
    assert net.object_head is not None
    with torch.no_grad():  # an object head that answers the same estimate for every image
        net.object_head[2].weight.zero_()
    images = torch.rand(4, 3, 32, 32)
    state = torch.rand(1, 41).expand(4, -1)
    out = net(images, state)
    spread = (out - out[0]).abs().max().item()
    if fc_feature_points:
        assert spread > 1e-4  # the feature points still reach the fully connected layers
    else:
        assert spread < 1e-6


def test_a_network_that_would_not_see_the_image_is_refused():
    with pytest.raises(ValueError, match="object_points"):
        CNNPolicyConfig(object_points=False, fc_feature_points=False)
