"""The iteration shared by the GPS algorithms: sample, fit, adapt the step, C-step, S-step.

An algorithm is a subclass that fills in some of the hooks of :class:`GPSAlgorithm`: which
policy samples (:meth:`~GPSAlgorithm._sampling_policy`), which controller the C-step stays
close to (:meth:`~GPSAlgorithm._references`), the C-step itself (:meth:`~GPSAlgorithm._c_step`,
LQR by default), how the step size adapts (:meth:`~GPSAlgorithm._adapted_step`) and what
follows the C-step (:meth:`~GPSAlgorithm._after_c_step`, e.g. the S-step).
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from typing import Any, ClassVar, NamedTuple

import numpy as np

from gps.agent import Agent, Policy, sample_all
from gps.algorithms.config import AlgorithmConfig, NoSettings
from gps.controllers.linear_gaussian import LinearGaussianController
from gps.cost.base import Cost
from gps.cost.quadratic import QuadraticCost, expected_cost, quadratic_expansion
from gps.dynamics.linear_gaussian import LinearGaussianDynamics, dynamics_points, fit_dynamics
from gps.dynamics.prior import GMMPrior
from gps.policy_opt.base import PolicyOpt
from gps.sample import SampleList
from gps.traj_opt.lqr import forward_pass
from gps.traj_opt.optimizer import optimize_trajectory
from gps.traj_opt.step_size import adapt_step_multiplier, kl_bound
from gps.utils.config import ConfigError

__all__ = ["CStepResult", "ConditionFit", "GPSAlgorithm", "IterationInfo", "expected_total_cost"]


class ConditionFit(NamedTuple):
    """What one iteration learned about one condition.

    Attributes:
        dynamics: Fitted linear-Gaussian dynamics.
        cost: Quadratic cost model around the samples.
        sample_costs: Each sample's cost per step, shape (N, T) (what PI2 weighs).
    """

    dynamics: LinearGaussianDynamics
    cost: QuadraticCost
    sample_costs: np.ndarray


class CStepResult(NamedTuple):
    """What a C-step returns for one condition.

    Attributes:
        controller: The new local controller.
        eta: The Lagrange multiplier (temperature) of its KL bound, warm start of the next.
        kl: KL divergence of the new controller to its reference (or the step's own
            measure of it), summed over steps.
    """

    controller: LinearGaussianController
    eta: float
    kl: float


class IterationInfo(NamedTuple):
    """Per-condition diagnostics of one iteration, each of shape (conditions,).

    Attributes:
        sample_cost: Mean total cost of this iteration's samples.
        success_rate: Fraction of samples the agent flagged successful.
        step_mult: Step multiplier used by the C-step.
        kl: KL divergence of the new controller to its reference.
        eta: Final η of the search.
    """

    sample_cost: np.ndarray
    success_rate: np.ndarray
    step_mult: np.ndarray
    kl: np.ndarray
    eta: np.ndarray


def expected_total_cost(controller: LinearGaussianController, fit: ConditionFit) -> float:
    """Expected total cost ``L(controller; dynamics, cost)`` under a fit (Laplace estimate)."""
    mu, sigma = forward_pass(controller, fit.dynamics)
    return float(expected_cost(fit.cost, mu, sigma).sum())


class GPSAlgorithm:
    """Local linear-Gaussian controllers improved by KL-constrained LQR on fitted dynamics.

    Subclasses choose what to sample (:meth:`_sampling_policy`), which controller the C-step
    stays close to (:meth:`_references`), the C-step (:meth:`_c_step`), the step size
    (:meth:`_adapted_step`) and what follows the C-step (:meth:`_after_c_step`). ``Settings``
    is the dataclass of the algorithm's own settings (``config.settings``).
    """

    Settings: ClassVar[type] = NoSettings
    requires_policy: ClassVar[bool] = False
    """True if the algorithm trains a global policy and needs ``policy_opt``."""

    def __init__(self, agent: Agent, cost: Cost, config: AlgorithmConfig,
                 initial_controllers: Sequence[LinearGaussianController],
                 policy_opt: PolicyOpt | None = None):
        """Start from one initial controller per condition of ``agent``.

        Every algorithm takes these arguments (see :func:`gps.algorithms.make_algorithm`).

        Args:
            agent: The task.
            cost: Its cost.
            config: Shared settings; ``config.settings`` is an instance of ``Settings``, or
                None for its defaults.
            initial_controllers: One controller per condition.
            policy_opt: The global policy's optimiser; None for an algorithm without one.

        Raises:
            ValueError: The number or the shapes of the controllers do not match the agent,
                or the algorithm needs a policy optimiser and got None.
            ConfigError: ``config.settings`` is not this algorithm's settings type.
        """
        if len(initial_controllers) != agent.conditions:
            raise ValueError(f"need one initial controller per condition ({agent.conditions}), "
                             f"got {len(initial_controllers)}")
        for m, controller in enumerate(initial_controllers):
            expected = (agent.T, agent.dU, agent.dX)
            if controller.K.shape != expected:
                raise ValueError(f"initial controller {m}: K must have shape (T, dU, dX) = "
                                 f"{expected}, got {controller.K.shape}")
        if self.requires_policy and policy_opt is None:
            raise ValueError(f"{type(self).__name__} trains a global policy: it needs a "
                             "policy optimiser (policy_opt)")
        settings = self.Settings() if config.settings is None else config.settings
        if not isinstance(settings, self.Settings):
            raise ConfigError(f"{type(self).__name__} needs settings of type "
                              f"{self.Settings.__name__}, got {type(settings).__name__}")
        self.agent, self.cost, self.config = agent, cost, config
        self.settings: Any = settings
        self.policy_opt = policy_opt
        M = agent.conditions
        self.controllers = list(initial_controllers)
        self.step_mult = np.full(M, config.step.initial_step_mult)
        self.eta = np.ones(M)
        self.iteration_count = 0
        self.rng = np.random.default_rng(config.seed)
        prior = config.dynamics.prior
        self.dynamics_priors = [GMMPrior(prior) if prior else None for _ in range(M)]
        self._previous: list[tuple[LinearGaussianController, ConditionFit]] = []
        self.last_timings: dict[str, float] = {}
        """Seconds spent in each phase of the latest iteration (sampling, dynamics,
        policy_linearization, traj_opt, policy_training)."""
        self._timer_stack: list[float] = []
        self.last_samples: list[SampleList] = []
        """The latest iteration's samples, one list per condition (e.g. to save them)."""

    @contextmanager
    def _timed(self, phase: str) -> Iterator[None]:
        """Add the block's wall time to ``last_timings[phase]``, nested phases excluded.

        A nested phase's time counts for the nested phase only (MDGPS trains the policy
        inside its iteration-0 references).
        """
        start = time.perf_counter()
        self._timer_stack.append(0.0)
        try:
            yield
        finally:
            elapsed = time.perf_counter() - start
            nested = self._timer_stack.pop()
            self.last_timings[phase] = self.last_timings.get(phase, 0.0) + elapsed - nested
            if self._timer_stack:
                self._timer_stack[-1] += elapsed

    def iteration(self) -> IterationInfo:
        """Run one iteration of the algorithm and return its diagnostics."""
        M = self.agent.conditions
        self.last_timings = {}
        with self._timed("sampling"):
            samples = self.last_samples = self._collect()
        with self._timed("dynamics"):
            fits = [self._fit_condition(m, samples[m]) for m in range(M)]
        with self._timed("policy_linearization"):
            references = self._references(samples)
        with self._timed("traj_opt"):
            if self._previous:
                self.step_mult = self._adapted_steps(references, fits)
            kl = np.zeros(M)
            for m in range(M):
                eps = kl_bound(self.config.step, self.step_mult[m], self.agent.T)
                result = self._c_step(m, samples[m], fits[m], references[m], eps)
                self.controllers[m], self.eta[m], kl[m] = (result.controller, result.eta,
                                                           result.kl)
        with self._timed("policy_training"):
            self._after_c_step(samples)
        self._previous = list(zip(references, fits, strict=True))
        self.iteration_count += 1
        costs = [np.sum([c.sum() for c in fit.sample_costs]) / len(fit.sample_costs)
                 for fit in fits]
        return IterationInfo(np.array(costs), np.array([sl.success.mean() for sl in samples]),
                             self.step_mult.copy(), kl, self.eta.copy())

    def state_dict(self) -> dict[str, Any]:
        """Everything the iterations so far changed, as arrays and plain data.

        With :meth:`load_state_dict` on an algorithm built from the same agent, cost and
        config, the next iteration is the one an uninterrupted run would have made.
        """
        return {
            "controllers": [c.state_dict() for c in self.controllers],
            "step_mult": self.step_mult.copy(), "eta": self.eta.copy(),
            "iteration_count": self.iteration_count,
            "rng": self.rng.bit_generator.state,
            "dynamics_priors": [p.state_dict() if p is not None else None
                                for p in self.dynamics_priors],
            "previous": [{"reference": ref.state_dict(),
                          "dynamics": {f.name: getattr(fit.dynamics, f.name)
                                       for f in dataclasses.fields(fit.dynamics)},
                          "cost": fit.cost._asdict(), "sample_costs": fit.sample_costs}
                         for ref, fit in self._previous],
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore what :meth:`state_dict` saved."""
        self.controllers = [LinearGaussianController.from_state_dict(c)
                            for c in state["controllers"]]
        self.step_mult = np.array(state["step_mult"], dtype=float)
        self.eta = np.array(state["eta"], dtype=float)
        self.iteration_count = int(state["iteration_count"])
        self.rng.bit_generator.state = state["rng"]
        for prior, prior_state in zip(self.dynamics_priors, state["dynamics_priors"],
                                      strict=True):
            if prior is not None:
                prior.load_state_dict(prior_state)
        self._previous = [
            (LinearGaussianController.from_state_dict(p["reference"]),
             ConditionFit(LinearGaussianDynamics(**p["dynamics"]), QuadraticCost(**p["cost"]),
                          np.asarray(p.get("sample_costs", np.zeros((0, self.agent.T))))))
            for p in state["previous"]]

    def _collect(self) -> list[SampleList]:
        """``samples_per_condition`` rollouts of every condition's sampling policy.

        Each rollout gets its own generator, seeded from the algorithm's, so a parallel
        agent (:class:`gps.agent.BatchAgent`) returns the samples a serial one would.
        """
        n, M = self.config.samples_per_condition, self.agent.conditions
        policies = [self._sampling_policy(m) for m in range(M)]
        requests = [(policies[m], m) for m in range(M) for _ in range(n)]
        seeds = self.rng.integers(0, 2**63, size=len(requests)).tolist()
        samples = sample_all(self.agent, requests, seeds)
        return [SampleList(samples[m * n:(m + 1) * n]) for m in range(M)]

    def _fit_condition(self, m: int, samples: SampleList) -> ConditionFit:
        prior = self.dynamics_priors[m]
        if prior is not None:
            prior.update(dynamics_points(samples.X, samples.U))
        dynamics = fit_dynamics(samples.X, samples.U, prior, self.config.dynamics)
        approxes = [self.cost.evaluate(s.X, s.U, s.success) for s in samples]
        return ConditionFit(dynamics, quadratic_expansion(approxes, samples.X, samples.U),
                            np.stack([a.l for a in approxes]))

    def _c_step(self, m: int, samples: SampleList, fit: ConditionFit,
                reference: LinearGaussianController, eps: float) -> CStepResult:
        """The C-step of condition ``m``: the new local controller, KL-bounded by ``eps``.

        By default, LQR on the fitted dynamics and cost model with ``KL(p ‖ reference) ≤ eps``
        (Levine & Abbeel 2014, eq. (2); the dual search of
        :func:`gps.traj_opt.optimize_trajectory`), warm-started from the last η.

        Args:
            m: Condition.
            samples: This iteration's samples of the condition (``fit.sample_costs`` holds
                their costs).
            fit: Dynamics and cost model fitted to them.
            reference: The controller the step is KL-constrained to.
            eps: The KL bound, summed over steps.
        """
        result = optimize_trajectory(fit.dynamics, fit.cost, reference, eps, self.eta[m],
                                     self.config.traj_opt)
        return CStepResult(result.controller, result.eta, result.kl)

    def _adapted_steps(self, references: Sequence[LinearGaussianController],
                       fits: Sequence[ConditionFit]) -> np.ndarray:
        """The new step multipliers (M,), from the second iteration on.

        By default each condition's own (:meth:`_adapted_step`).
        """
        return np.array([self._adapted_step(m, references[m], fits[m])
                         for m in range(len(fits))])

    def _adapted_step(self, m: int, reference: LinearGaussianController,
                      fit: ConditionFit) -> float:
        """The new step multiplier of condition ``m`` from predicted vs actual improvement."""
        previous_reference, previous_fit = self._previous[m]
        return adapt_step_multiplier(
            self.step_mult[m],
            previous=expected_total_cost(previous_reference, previous_fit),
            predicted=expected_total_cost(self.controllers[m], previous_fit),
            actual=expected_total_cost(reference, fit),
            config=self.config.step)

    def _sampling_policy(self, m: int) -> Policy:
        """The policy whose rollouts condition ``m`` collects (default: its local controller)."""
        return self.controllers[m]

    def _sampled_from(self, m: int, reference: LinearGaussianController
                      ) -> LinearGaussianController:
        """The linear-Gaussian controller this iteration's samples of ``m`` were drawn from.

        A sample-based C-step (PI2) weighs the samples relative to it. Default: the local
        controller, which :meth:`_sampling_policy` rolls out.
        """
        return self.controllers[m]

    def _references(self, samples: Sequence[SampleList]) -> list[LinearGaussianController]:
        """The controller each condition's C-step is KL-constrained to."""
        raise NotImplementedError

    def _after_c_step(self, samples: Sequence[SampleList]) -> None:
        """Work after the C-step (the S-step in MDGPS); nothing by default."""
