"""Networks train on ``auto``: CUDA where torch sees it, else the CPU; nothing needs a GPU."""

import numpy as np
import pytest
import torch

from gps.policy_opt import TorchPolicyOpt, TorchPolicyOptConfig
from gps.utils.config import ConfigError
from gps.utils.numerics import resolve_device
from pipelines.visuomotor.config import load_run_config

CUDA = torch.cuda.is_available()


def test_auto_is_cuda_where_torch_sees_it_else_the_cpu():
    assert resolve_device("auto") == torch.device("cuda" if CUDA else "cpu")
    assert resolve_device("cpu") == torch.device("cpu")
    with pytest.raises(ValueError, match="'tpu'"):
        resolve_device("tpu")


@pytest.mark.skipif(CUDA, reason="needs a machine without CUDA")
def test_cuda_without_a_gpu_is_refused_by_name():
    with pytest.raises(ValueError, match="no CUDA device"):
        resolve_device("cuda")
    with pytest.raises(ConfigError, match="policy.device"):
        load_run_config("quickstart", ["policy.device=cuda"])


def _fit(device):
    rng = np.random.default_rng(0)
    obs = rng.standard_normal((4, 5, 3))
    mu = obs @ rng.standard_normal((3, 2))
    prec = np.broadcast_to(np.eye(2), (4, 5, 2, 2)).copy()
    opt = TorchPolicyOpt(TorchPolicyOptConfig(iterations=200, batch_size=8, device=device),
                         3, 2)
    opt.update(obs, mu, prec, np.ones((4, 5)))
    return opt


def test_the_s_step_on_auto_leaves_the_policy_on_the_cpu_and_fits():
    opt = _fit("auto")
    assert all(p.device.type == "cpu" for p in opt.policy.network.parameters())
    assert opt.last_loss < 0.1
    if not CUDA:  # auto is the CPU here: the same steps, the same weights
        reference = _fit("cpu")
        for a, b in zip(opt.policy.network.parameters(), reference.policy.network.parameters(),
                        strict=True):
            torch.testing.assert_close(a, b, rtol=0, atol=0)
