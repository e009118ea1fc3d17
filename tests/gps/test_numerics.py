"""Denormal flushing: values below float32's normal range become zero in torch's kernels."""

import torch

from gps.utils.numerics import flush_denormals


def test_flush_denormals_zeroes_denormal_results():
    tiny = torch.tensor([1e-30], dtype=torch.float32)
    try:
        torch.set_flush_denormal(False)
        assert (tiny * 1e-10).item() != 0.0  # a denormal (~1e-40) survives by default
        flush_denormals()
        assert (tiny * 1e-10).item() == 0.0
        assert (tiny * 1e-5).item() > 0.0  # normal numbers are untouched
    finally:
        torch.set_flush_denormal(True)


def test_torch_threads_restores_the_count():
    from gps.utils.numerics import torch_threads

    before = torch.get_num_threads()
    with torch_threads(1):
        assert torch.get_num_threads() == 1
    assert torch.get_num_threads() == before
    with torch_threads(None):
        assert torch.get_num_threads() == before
