"""Process-wide floating-point settings that keep CPU training fast."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

import torch

__all__ = ["flush_denormals", "resolve_device", "torch_threads"]


def flush_denormals() -> None:
    """Flush denormal floats to zero in torch's CPU kernels (FTZ/DAZ), from here on.

    The spatial softmax's probabilities far from a feature's peak are ~1e-30 and smaller, and
    the gradients that flow back through them into the conv layers are denormal numbers, which
    x86 CPUs process ~100x slower than normal ones: measured here, the CNN's training step ran
    at ~560 images/s on real camera frames against ~1100 on uniform noise (2 threads), and at
    ~1120 on real frames with denormals flushed. Flushing changes values below ~1e-38 to 0,
    far below anything the networks resolve.

    The mode is per thread and new threads inherit it, so call this before torch runs its
    first parallel kernel in the process (the CLI does at start-up; so do the training entry
    point and the worker processes); called later, the intra-op pool's threads keep the old
    mode.
    """
    torch.set_flush_denormal(True)


@contextmanager
def torch_threads(n: int | None) -> Iterator[None]:
    """Run the block with ``n`` torch CPU threads (None: unchanged), then restore the count.

    A job that runs in the caller's process (a one-worker backend, a test) must not leave its
    thread count behind: the count changes the summation order of torch's kernels, and with
    it the bits of everything trained afterwards.
    """
    before = torch.get_num_threads()
    if n:
        torch.set_num_threads(n)
    try:
        yield
    finally:
        torch.set_num_threads(before)


def resolve_device(name: str) -> torch.device:
    """The torch device a network trains on: ``auto`` is CUDA when torch sees it, else the CPU.

    Args:
        name: ``auto``, ``cpu``, ``cuda`` or ``cuda:N``.

    Raises:
        ValueError: An unknown name, or CUDA asked for where torch sees none.
    """
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if name != "cpu" and not (name == "cuda" or name.startswith("cuda:")):
        raise ValueError(f"unknown device {name!r}; expected 'auto', 'cpu', 'cuda' or 'cuda:N'")
    if name != "cpu" and not torch.cuda.is_available():
        raise ValueError(f"device {name!r} asked for, but torch sees no CUDA device "
                         "(use 'auto' or 'cpu')")
    return torch.device(name)
