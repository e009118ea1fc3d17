"""The torch global policy and its precision-weighted supervised optimiser."""

from __future__ import annotations

import contextlib
import copy
import dataclasses
import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import torch
from torch import nn
from tqdm import tqdm

from gps.utils.numerics import resolve_device, torch_threads

__all__ = ["NetworkFactory", "ObservationShift", "TorchPolicy", "TorchPolicyOpt",
           "TorchPolicyOptConfig", "mlp"]

NetworkFactory = Callable[[int, int], nn.Module]
"""Builds a network mapping normalised observations (B, dO) to mean actions (B, dU)."""


def mlp(dO: int, dU: int, hidden: Sequence[int] = (40, 40),
        activation: type[nn.Module] = nn.Tanh) -> nn.Module:
    """A small multilayer perceptron, the default network (and the one the tests use).

    Tanh by default: its bounded hidden units keep the policy from extrapolating explosively
    outside the states the local controllers visited (a ReLU net's closed loop can diverge
    there, and its linearisation then misleads the C-step).
    """
    sizes = [dO, *hidden]
    layers: list[nn.Module] = []
    for a, b in zip(sizes[:-1], sizes[1:], strict=True):
        layers += [nn.Linear(a, b), activation()]
    layers.append(nn.Linear(sizes[-1], dU))
    return nn.Sequential(*layers)


@dataclasses.dataclass(frozen=True)
class ObservationShift:
    """Random shifts of the observations along fixed directions, drawn anew in every S-step batch.

    Each batch's observations become ``o + Σ_j c_j·directions[j]`` with ``c_j`` uniform in
    ``±half_widths[j]``, while the targets stay as they are. This teaches the policy that the
    target actions do not depend on those directions of the observation: for a posture given
    by a planner with a random error, and a target that the local controllers computed from
    the true state, the posture's error is exactly such a direction (Levine, Finn, Darrell,
    Abbeel 2016 train on observations with privileged targets in the same way).

    Attributes:
        directions: (k, dO) observation-space directions, in raw observation units.
        half_widths: (k,) half-widths of the uniform coefficients.
    """

    directions: np.ndarray
    half_widths: np.ndarray

    def __post_init__(self) -> None:
        if self.directions.ndim != 2 or self.half_widths.shape != (len(self.directions),):
            raise ValueError(f"ObservationShift needs directions (k, dO) and half_widths (k,), "
                             f"got {self.directions.shape} and {self.half_widths.shape}")
        if not (np.all(np.isfinite(self.directions)) and np.all(self.half_widths >= 0)):
            raise ValueError("ObservationShift needs finite directions and half_widths >= 0")


@dataclasses.dataclass(frozen=True)
class TorchPolicyOptConfig:
    """Settings of the S-step (Montgomery & Levine 2016; Levine et al. 2016)."""

    iterations: int = 2000
    """Adam steps per call of ``update``."""
    batch_size: int = 64
    """Samples (time steps) per Adam step."""
    learning_rate: float = 1e-3
    """Adam learning rate."""
    excluded_obs_indices: tuple[int, ...] = ()
    """Observation entries left unnormalised (e.g. image pixels)."""
    min_std: float = 1e-3
    """Observation entries whose standard deviation in the first S-step is below this are
    constant to the network: they normalise to 0 whatever their value (std = ∞). A floor
    would instead amplify a test-time change the network never saw by ``1/min_std`` (e.g. the
    posture's height for an object lower than every training object)."""
    seed: int = 0
    """Seed of the network initialisation and the batch order."""
    progress: bool = False
    """Show a progress bar over the Adam steps of each update."""
    validation_fraction: float = 0.0
    """Share of the samples held out for early stopping (0: off, every sample trains)."""
    patience: int = 0
    """With a validation split: Adam steps without a lower validation loss before stopping
    (0: never stop early, only keep the best weights)."""
    validation_interval: int = 50
    """Adam steps between validation losses."""
    device: str = "auto"
    """Where the Adam steps run: ``auto`` (CUDA when torch sees it, else the CPU), ``cpu`` or
    ``cuda[:N]``. The policy itself stays on the CPU between updates (rollouts run there);
    the batch order does not depend on the device."""

    def __post_init__(self) -> None:
        if not 0.0 <= self.validation_fraction < 1.0 or self.patience < 0 \
                or self.validation_interval < 1:
            raise ValueError("TorchPolicyOptConfig needs 0 <= validation_fraction < 1, "
                             "patience >= 0 and validation_interval >= 1")
        if self.iterations < 1 or self.batch_size < 1:
            raise ValueError(f"TorchPolicyOptConfig.iterations and batch_size must be >= 1, "
                             f"got {self.iterations}, {self.batch_size}")
        if self.learning_rate <= 0 or self.min_std <= 0:
            raise ValueError("TorchPolicyOptConfig.learning_rate and min_std must be > 0")
        if any(i < 0 for i in self.excluded_obs_indices):
            raise ValueError("TorchPolicyOptConfig.excluded_obs_indices must be >= 0")
        resolve_device(self.device)


class TorchPolicy:
    """``π(u | o) = N(net((o − mean) / std), pol_covar)`` with frozen normalisation."""

    def __init__(self, network: nn.Module, dO: int, dU: int):
        """Wrap ``network``; normalisation starts as identity and covariance as identity."""
        self.network = network
        self.dO, self.dU = dO, dU
        self.obs_mean = np.zeros(dO)
        self.obs_std = np.ones(dO)
        self.pol_covar: np.ndarray = np.eye(dU)
        self.chol_pol_covar: np.ndarray = np.eye(dU)

    def set_covariance(self, pol_covar: np.ndarray) -> None:
        """Set the action noise covariance (dU, dU) and its Cholesky factor together."""
        self.pol_covar = 0.5 * (pol_covar + pol_covar.T)
        self.chol_pol_covar = np.linalg.cholesky(self.pol_covar)

    def mean(self, obs: np.ndarray) -> np.ndarray:
        """Mean actions (..., dU) for observations (..., dO)."""
        flat = ((obs - self.obs_mean) / self.obs_std).reshape(-1, self.dO)
        with torch.no_grad():
            out = self.network(torch.as_tensor(flat, dtype=torch.float32)).double().numpy()
        return out.reshape(*obs.shape[:-1], self.dU)

    def act(self, x: np.ndarray, obs: np.ndarray, t: int, noise: np.ndarray) -> np.ndarray:
        """Mean action for ``obs`` (dO,) plus ``chol(Σ) @ noise``; ``x`` and ``t`` are unused."""
        return self.mean(obs) + self.chol_pol_covar @ noise

    def prob(self, obs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Means (N, T, dU) and covariances (N, T, dU, dU) for observations (N, T, dO)."""
        mu = self.mean(obs)
        return mu, np.broadcast_to(self.pol_covar, (*mu.shape, self.dU)).copy()

    def mean_jacobian(self, obs: np.ndarray, columns: np.ndarray,
                      batch: int = 1024) -> tuple[np.ndarray, np.ndarray]:
        """Means (..., dU) and ``∂μ/∂o[columns]`` (..., dU, C) for observations (..., dO).

        One backward pass per action dimension through the network, in batches of ``batch``
        observations (a network that needs no gradient in its other inputs, as the CNN in its
        pixels, skips their layers' backward pass).
        """
        columns = np.asarray(columns)
        flat = ((obs - self.obs_mean) / self.obs_std).reshape(-1, self.dO)
        index = torch.as_tensor(columns)
        means, jacobians = [], []
        for chunk in torch.as_tensor(flat, dtype=torch.float32).split(batch):
            entries = chunk[:, index].clone().requires_grad_(True)
            inputs = chunk.index_copy(1, index, entries)
            out = self.network(inputs)
            rows = [torch.autograd.grad(out[:, i].sum(), entries, retain_graph=True)[0]
                    for i in range(self.dU)]
            means.append(out.detach().double())
            jacobians.append(torch.stack(rows, dim=1).double())
        shape = obs.shape[:-1]
        jacobian = torch.cat(jacobians).numpy() / self.obs_std[columns]
        return (torch.cat(means).numpy().reshape(*shape, self.dU),
                jacobian.reshape(*shape, self.dU, len(columns)))

    def state_dict(self) -> dict[str, Any]:
        """Network weights, normalisation and covariance (what a checkpoint must hold)."""
        return {"network": self.network.state_dict(), "obs_mean": torch.tensor(self.obs_mean),
                "obs_std": torch.tensor(self.obs_std), "pol_covar": torch.tensor(self.pol_covar)}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore what :meth:`state_dict` saved."""
        self.network.load_state_dict(state["network"])
        self.obs_mean = state["obs_mean"].numpy().copy()
        self.obs_std = state["obs_std"].numpy().copy()
        self.set_covariance(state["pol_covar"].numpy().copy())


class TorchPolicyOpt:
    """Trains a :class:`TorchPolicy` with the GPS precision-weighted loss and Adam."""

    def __init__(self, config: TorchPolicyOptConfig, dO: int, dU: int,
                 network_factory: NetworkFactory = mlp, shift: ObservationShift | None = None):
        """Build the network with ``network_factory(dO, dU)`` after seeding torch.

        ``shift`` randomly shifts every training batch's observations (see
        :class:`ObservationShift`); None trains on the observations as sampled.
        """
        if dO < 1 or dU < 1:
            raise ValueError(f"TorchPolicyOpt needs dO, dU >= 1, got {dO}, {dU}")
        if shift is not None and shift.directions.shape[1] != dO:
            raise ValueError(f"ObservationShift directions must have dO={dO} columns, got "
                             f"{shift.directions.shape[1]}")
        self.shift = shift
        if any(i >= dO for i in config.excluded_obs_indices):
            raise ValueError(f"excluded_obs_indices must be < dO={dO}")
        self.config = config
        torch.manual_seed(config.seed)
        self._policy = TorchPolicy(network_factory(dO, dU), dO, dU)
        self._optimizer = torch.optim.Adam(self._policy.network.parameters(),
                                           lr=config.learning_rate)
        self._generator = torch.Generator().manual_seed(config.seed)
        self._normalised = False
        self.last_loss = float("nan")
        """Mean loss over the last 100 Adam steps of the latest ``update``."""
        self.validation_losses: list[float] = []
        """Validation losses of the latest ``update`` (empty without a validation split)."""
        self.steps_taken = 0
        """Adam steps of the latest ``update`` (fewer than ``iterations`` if it stopped)."""
        self.last_timings: dict[str, float] = {}
        """Seconds of the latest ``update``: ``prepare`` (normalisation, tensors) and
        ``adam`` (the loop of Adam steps) — for the data-pipeline benchmark."""

    @property
    def policy(self) -> TorchPolicy:
        """The policy being trained."""
        return self._policy

    def update(self, obs: np.ndarray, target_mu: np.ndarray, target_prec: np.ndarray,
               target_wt: np.ndarray) -> None:
        """Fit the policy: minimise ``Σ w (u − μ)ᵀ Λ (u − μ) / (2·batch)`` over random batches.

        The observation normalisation is computed on the first call and then frozen; weights
        are rescaled to mean one; the policy covariance becomes the inverse of the
        weighted mean precision. See :meth:`gps.policy_opt.PolicyOpt.update` for shapes.

        With ``validation_fraction > 0`` a random share of the N·T samples is held out: the
        validation loss is computed every ``validation_interval`` steps, the weights with the
        lowest one are restored at the end, and training stops after ``patience`` steps
        without improvement: early stopping, as in Chebotar et al. (generalizing regrasping)
        §2.3.
        """
        start = time.perf_counter()
        policy = self._policy
        N, T, dO = obs.shape
        dU = policy.dU
        expected = {"obs": (N, T, policy.dO), "target_mu": (N, T, dU),
                    "target_prec": (N, T, dU, dU), "target_wt": (N, T)}
        for (name, shape), value in zip(expected.items(),
                                        (obs, target_mu, target_prec, target_wt), strict=True):
            if value.shape != shape:
                raise ValueError(f"{name} must have shape {shape}, got {value.shape}")
        flat_obs = obs.reshape(N * T, dO)
        if not self._normalised:
            self._freeze_normalisation(flat_obs)
        wt = target_wt.reshape(N * T)
        wt = wt * (N * T / wt.sum())
        prec = target_prec.reshape(N * T, dU, dU)
        mean_prec = np.einsum("n,nij->ij", wt, prec) / wt.sum()
        policy.set_covariance(np.linalg.inv(mean_prec))

        device = resolve_device(self.config.device)
        policy.network.to(device)
        inputs = torch.as_tensor((flat_obs - policy.obs_mean) / policy.obs_std,
                                 dtype=torch.float32, device=device)
        targets = torch.as_tensor(target_mu.reshape(N * T, dU), dtype=torch.float32,
                                  device=device)
        weighted_prec = torch.as_tensor(wt[:, None, None] * prec, dtype=torch.float32,
                                        device=device)
        train = torch.arange(N * T)
        stopper = None
        if self.config.validation_fraction > 0:
            order = torch.randperm(N * T, generator=self._generator)
            n_val = max(1, round(self.config.validation_fraction * N * T))
            if n_val >= N * T:
                raise ValueError("validation_fraction leaves no training sample")
            stopper = _EarlyStopping(policy.network, inputs[order[:n_val]],
                                     targets[order[:n_val]], weighted_prec[order[:n_val]])
            train = order[n_val:]
        batch = min(self.config.batch_size, train.numel())
        shift = None
        if self.shift is not None and np.any(self.shift.half_widths > 0):
            # the directions in normalised units, scaled by the half-widths: c ~ U(-1, 1)
            shift = torch.as_tensor(self.shift.half_widths[:, None] * self.shift.directions
                                    / policy.obs_std, dtype=torch.float32, device=device)
        model, inputs, shift = _cached_encoding(policy.network, inputs, shift)
        # encoded inputs leave only small dense layers per step, where torch's worker threads
        # add synchronisation and nothing else (up to 6x slower on a busy 2-core machine)
        threads = torch_threads(1) if model is not policy.network else contextlib.nullcontext()
        try:
            with threads:
                self._adam_steps(model, inputs, targets, weighted_prec, train, shift, batch,
                                 stopper, start)
        finally:
            policy.network.to("cpu")

    def _adam_steps(self, model: Callable[[torch.Tensor], torch.Tensor], inputs: torch.Tensor,
                    targets: torch.Tensor, weighted_prec: torch.Tensor, train: torch.Tensor,
                    shift: torch.Tensor | None, batch: int, stopper: _EarlyStopping | None,
                    start: float) -> None:
        policy = self._policy
        losses = []
        policy.network.train()
        steps = tqdm(range(self.config.iterations), desc="S-step", unit="step", leave=False,
                     disable=None if self.config.progress else True)
        self.steps_taken = 0
        loop_start = time.perf_counter()
        device = inputs.device
        for step in steps:
            # drawn on the CPU generator whatever the device: the same batches everywhere
            idx = train[torch.randint(train.numel(), (batch,), generator=self._generator)]
            idx = idx.to(device)
            batch_inputs = inputs[idx]
            if shift is not None:
                c = torch.rand(batch, len(shift), generator=self._generator) * 2.0 - 1.0
                batch_inputs = batch_inputs + c.to(device) @ shift
            diff = model(batch_inputs) - targets[idx]
            loss = torch.einsum("bi,bij,bj->", diff, weighted_prec[idx], diff) / (2 * batch)
            self._optimizer.zero_grad()
            loss.backward()
            self._optimizer.step()
            losses.append(loss.item())
            self.steps_taken = step + 1
            if stopper is not None and self.steps_taken % self.config.validation_interval == 0 \
                    and stopper.check(self.steps_taken, self.config.patience):
                break
        if stopper is not None:
            if self.steps_taken % self.config.validation_interval:
                stopper.check(self.steps_taken, 0)  # the last steps count too
            stopper.restore()
            self.validation_losses = stopper.losses
        policy.network.eval()
        self.last_loss = float(np.mean(losses[-100:]))
        end = time.perf_counter()
        self.last_timings = {"prepare": loop_start - start, "adam": end - loop_start}

    def state_dict(self) -> dict[str, Any]:
        """Policy, Adam state, batch-order generator and normalisation flag (checkpoints)."""
        return {"policy": self._policy.state_dict(), "optimizer": self._optimizer.state_dict(),
                "generator": self._generator.get_state(), "normalised": self._normalised,
                "last_loss": self.last_loss}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore what :meth:`state_dict` saved."""
        self._policy.load_state_dict(state["policy"])
        self._optimizer.load_state_dict(state["optimizer"])
        self._generator.set_state(state["generator"])
        self._normalised = bool(state["normalised"])
        self.last_loss = float(state["last_loss"])

    def _freeze_normalisation(self, flat_obs: np.ndarray) -> None:
        """Fix the observation normalisation from the first S-step's observations.

        A network with a ``set_input_normalization(mean, std)`` method receives the statistics
        and normalises its raw inputs itself (keeping them in its state dict, e.g. to read
        some inputs in their own units); otherwise the policy normalises before the network.
        """
        mean = flat_obs.mean(axis=0)
        std = flat_obs.std(axis=0)
        std[std < self.config.min_std] = np.inf  # constant in training: no say at test time
        excluded = list(self.config.excluded_obs_indices)
        mean[excluded], std[excluded] = 0.0, 1.0
        own = getattr(self._policy.network, "set_input_normalization", None)
        if callable(own):
            own(mean, std)
            mean, std = np.zeros_like(mean), np.ones_like(std)
        self._policy.obs_mean, self._policy.obs_std = mean, std
        self._normalised = True


def _cached_encoding(network: nn.Module, inputs: torch.Tensor, shift: torch.Tensor | None
                     ) -> tuple[Callable[[torch.Tensor], torch.Tensor], torch.Tensor,
                                torch.Tensor | None]:
    """The function an S-step trains, its inputs, and the shift in those inputs' columns.

    A network whose encoder is frozen (``frozen_encoder``, with ``encode``, ``decode`` and the
    ``passthrough`` count of trailing input columns ``encode`` copies unchanged) is trained on
    its inputs encoded once: the Adam steps then run only the layers being trained, and give
    the same gradients as the whole network would. A shift that touches encoded columns
    rules this out (the network is then run whole).
    """
    if not getattr(network, "frozen_encoder", False):
        return network, inputs, shift
    p = int(network.passthrough)  # type: ignore[arg-type]
    if shift is not None and bool(shift[:, :inputs.shape[1] - p].any()):
        return network, inputs, shift
    with torch.no_grad():
        z = torch.cat([network.encode(chunk)  # type: ignore[operator]
                       for chunk in inputs.split(1024)])
    if shift is not None:
        moved = torch.zeros(len(shift), z.shape[1], device=z.device)
        moved[:, z.shape[1] - p:] = shift[:, inputs.shape[1] - p:]
        shift = moved
    return network.decode, z, shift  # type: ignore[return-value]


class _EarlyStopping:
    """Validation loss of held-out samples, and the best weights seen so far."""

    def __init__(self, network: nn.Module, inputs: torch.Tensor, targets: torch.Tensor,
                 weighted_prec: torch.Tensor):
        self.network, self.inputs, self.targets, self.prec = network, inputs, targets, weighted_prec
        self.losses: list[float] = []
        self.best = float("inf")
        self.best_step = 0
        self.best_state = copy.deepcopy(network.state_dict())

    def check(self, step: int, patience: int) -> bool:
        """Record the validation loss at ``step``.

        Returns:
            True when ``patience`` steps passed without improvement (``patience`` 0: never).
        """
        with torch.no_grad():
            diff = self.network(self.inputs) - self.targets
            loss = float(torch.einsum("bi,bij,bj->", diff, self.prec, diff)) / (2 * len(diff))
        self.losses.append(loss)
        if loss < self.best:
            self.best, self.best_step = loss, step
            self.best_state = copy.deepcopy(self.network.state_dict())
        return patience > 0 and step - self.best_step >= patience

    def restore(self) -> None:
        """Load the best weights into the network."""
        self.network.load_state_dict(self.best_state)
