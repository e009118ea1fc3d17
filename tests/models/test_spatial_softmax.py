import pytest
import torch

from models.spatial_softmax import SpatialSoftmax


def blob(h: int, w: int, row: float, col: float, sigma: float = 1.0) -> torch.Tensor:
    """(1, 1, h, w) Gaussian bump of height 1 centred at (row, col), pixel units."""
    rows = torch.arange(h, dtype=torch.float64)[:, None]
    cols = torch.arange(w, dtype=torch.float64)[None, :]
    return torch.exp(-((rows - row) ** 2 + (cols - col) ** 2) / (2 * sigma**2))[None, None]


def pixel_to_coordinate(index: float, size: int) -> float:
    return -1.0 + 2.0 * index / (size - 1)


def test_keypoint_follows_a_blob_moving_right():
    softmax = SpatialSoftmax(temperature=0.02).double()
    h, w = 16, 24
    xs, ys = [], []
    for col in range(2, 22):
        point = softmax(blob(h, w, row=5.0, col=float(col)))[0].detach()
        xs.append(float(point[0]))
        ys.append(float(point[1]))
        assert point[0] == pytest.approx(pixel_to_coordinate(col, w), abs=0.02)
        assert point[1] == pytest.approx(pixel_to_coordinate(5, h), abs=0.02)
    assert all(b > a for a, b in zip(xs, xs[1:], strict=False))


def test_keypoint_x_is_monotone_at_the_initial_temperature():
    softmax = SpatialSoftmax().double()  # τ = 1: a soft estimate pulled toward the centre
    with torch.no_grad():
        xs = [float(softmax(10.0 * blob(16, 24, 8.0, col))[0, 0]) for col in range(1, 23)]
    assert all(b > a for a, b in zip(xs, xs[1:], strict=False))
    assert xs[0] < -0.5 and xs[-1] > 0.5


def test_output_is_translation_equivariant():
    softmax = SpatialSoftmax().double()
    h, w = 20, 20
    base = -30.0 + 30.0 * blob(h, w, 6.0, 7.0, sigma=1.5)  # near-zero weight away from the blob
    shifted = torch.roll(base, shifts=(3, 5), dims=(2, 3))
    with torch.no_grad():
        out, out_shifted = softmax(base)[0], softmax(shifted)[0]
    assert float(out_shifted[0] - out[0]) == pytest.approx(5 * 2 / (w - 1), abs=1e-9)
    assert float(out_shifted[1] - out[1]) == pytest.approx(3 * 2 / (h - 1), abs=1e-9)


def test_channels_are_interleaved_x_then_y():
    softmax = SpatialSoftmax(temperature=0.01).double()
    top_left = blob(9, 9, 0.0, 0.0, sigma=0.5)
    bottom_right_mid = blob(9, 9, 8.0, 4.0, sigma=0.5)
    out = softmax(torch.cat((top_left, bottom_right_mid), dim=1)).detach()
    assert out.shape == (1, 4)
    assert out[0].tolist() == pytest.approx([-1.0, -1.0, 0.0, 1.0], abs=1e-3)


def test_gradients_flow_to_input_and_temperature():
    softmax = SpatialSoftmax(temperature=0.7).double()
    x = torch.randn(2, 3, 4, 5, dtype=torch.float64, requires_grad=True)
    log_t = softmax.log_temperature.detach().clone().requires_grad_(True)

    def f(features, log_temperature):
        return torch.func.functional_call(softmax, {"log_temperature": log_temperature},
                                          (features,))

    assert torch.autograd.gradcheck(f, (x, log_t))
    softmax(x).sum().backward()
    assert softmax.log_temperature.grad is not None


def test_rejects_bad_arguments():
    with pytest.raises(ValueError, match="temperature"):
        SpatialSoftmax(temperature=0.0)
    with pytest.raises(ValueError, match="B, C, H, W"):
        SpatialSoftmax()(torch.zeros(3, 4, 5))
