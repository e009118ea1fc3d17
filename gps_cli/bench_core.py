"""``gps bench core``: timings of the GPS core kernels on one CPU thread.

``gps_cli.bench`` calls :func:`run_core`; figures are medians over ``repeats`` runs at
T=100, dX=32, dU=7 (LQR, dynamics) and on the point-mass task (MDGPS iteration).
"""

from __future__ import annotations

import argparse

import numpy as np
import torch
from threadpoolctl import threadpool_limits

from gps.algorithms import AlgorithmConfig, make_algorithm
from gps.controllers import LinearGaussianController
from gps.controllers.initializers import InitLQRConfig, init_lqr
from gps.cost import (
    ActionCost,
    ActionCostConfig,
    EndEffectorCost,
    EndEffectorCostConfig,
    QuadraticCost,
    SumCost,
)
from gps.dynamics import GMMPrior, GMMPriorConfig, dynamics_points, fit_dynamics
from gps.point_mass import PointMassAgent, PointMassConfig
from gps.policy_opt import TorchPolicyOpt, TorchPolicyOptConfig
from gps.traj_opt import StepSizeConfig, backward_pass, policy_kl_cost
from gps.utils.timing import median_ms

__all__ = ["add_arguments", "run_core"]

T, dX, dU, N = 100, 32, 7, 20


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ``--json`` and ``--repeats`` to the ``gps bench core`` parser."""
    parser.add_argument("--json", action="store_true", help="print the results as JSON")
    parser.add_argument("--repeats", type=int, default=7, help="runs per figure (median)")


def _linear_system(rng: np.random.Generator):
    A = np.eye(dX) + 0.05 * rng.standard_normal((dX, dX)) / np.sqrt(dX)
    B = 0.1 * rng.standard_normal((dX, dU))
    return A, B


def _rollouts(A, B, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    X = np.zeros((N, T, dX))
    U = rng.standard_normal((N, T, dU))
    X[:, 0] = rng.standard_normal((N, dX))
    for t in range(T - 1):
        X[:, t + 1] = X[:, t] @ A.T + U[:, t] @ B.T + 0.01 * rng.standard_normal((N, dX))
    return X, U


def _naive_backward(Fm: np.ndarray, fv: np.ndarray, Cm: np.ndarray, cv: np.ndarray) -> None:
    """The per-step numpy baseline: Q-function recursion with np.linalg calls."""
    Vxx, vx = np.zeros((dX, dX)), np.zeros(dX)
    for t in range(T - 1, -1, -1):
        Qtt, Qt = Cm[t].copy(), cv[t].copy()
        if t < T - 1:
            Qtt += Fm[t].T @ Vxx @ Fm[t]
            Qt += Fm[t].T @ (vx + Vxx @ fv[t])
        Quu, Qux, qu = Qtt[dX:, dX:], Qtt[dX:, :dX], Qt[dX:]
        np.linalg.cholesky(Quu)
        inv_Quu = np.linalg.inv(Quu)
        K, k = -inv_Quu @ Qux, -inv_Quu @ qu
        Vxx = Qtt[:dX, :dX] + Qux.T @ K
        vx = Qt[:dX] + Qux.T @ k
        Vxx = 0.5 * (Vxx + Vxx.T)


def _lqr_figures(rng: np.random.Generator, repeats: int) -> dict[str, float]:
    A, B = _linear_system(rng)
    X, U = _rollouts(A, B, rng)
    dynamics = fit_dynamics(X, U)
    D = dX + dU
    H = rng.standard_normal((T, D, D))
    cost = QuadraticCost(H @ np.swapaxes(H, 1, 2) / D + 0.1 * np.eye(D),
                         rng.standard_normal((T, D)), np.zeros(T))
    reference = LinearGaussianController(np.zeros((T, dU, dX)), np.zeros((T, dU)),
                                         np.tile(np.eye(dU), (T, 1, 1)))
    kl_cost = policy_kl_cost(reference)
    # Warm-up builds the dynamics' homogeneous form once, as the first pass of an η search does.
    backward_pass(dynamics, cost, 1.0, kl_cost)
    ours = median_ms(lambda: backward_pass(dynamics, cost, 1.0, kl_cost), 5 * repeats)
    naive = median_ms(lambda: _naive_backward(dynamics.Fm, dynamics.fv, cost.Cm, cost.cv),
                       5 * repeats)
    return {"lqr_backward_ms": ours, "lqr_naive_ms": naive, "lqr_speedup_vs_naive": naive / ours}


def _dynamics_figures(rng: np.random.Generator, repeats: int) -> dict[str, float]:
    A, B = _linear_system(rng)
    prior = GMMPrior(GMMPriorConfig())
    for _ in range(2):  # earlier iterations: the prior's cold start is not part of the figure
        prior.update(dynamics_points(*_rollouts(A, B, rng)))
    X, U = _rollouts(A, B, rng)
    update = median_ms(lambda: prior.update(dynamics_points(X, U)), max(1, repeats // 2))
    fit = median_ms(lambda: fit_dynamics(X, U, prior), repeats)
    evaluate = median_ms(lambda: prior.evaluate(dynamics_points(X, U)), repeats)
    return {"dynamics_fit_ms": fit, "dynamics_prior_eval_ms": evaluate,
            "dynamics_prior_update_ms": update,
            "dynamics_prior_em_iterations": float(prior.last_em_iterations)}


def _mdgps_figure(repeats: int) -> dict[str, float]:
    rng = np.random.default_rng(1)
    pairs = [tuple(tuple(v) for v in rng.uniform(-1, 1, (4, 2))) for _ in range(2)]
    agent = PointMassAgent(PointMassConfig(starts=pairs[0], targets=pairs[1], T=40))
    cost = SumCost([EndEffectorCost(EndEffectorCostConfig(start=0, size=2, w_l2=1.0, w_log=0.1,
                                                          alpha=1e-2, ramp="quadratic",
                                                          final_weight=10.0)),
                    ActionCost(ActionCostConfig(w_u=1e-3))])
    init = [init_lqr(agent.initial_state(m), agent.T, agent.dU, InitLQRConfig())
            for m in range(agent.conditions)]
    policy_opt = TorchPolicyOpt(TorchPolicyOptConfig(iterations=1000), agent.dO, agent.dU)
    config = AlgorithmConfig(samples_per_condition=8,
                             step=StepSizeConfig(kl_step=1.0, min_step_mult=0.5,
                                                 max_step_mult=3.0))
    algorithm = make_algorithm("mdgps", agent, cost, config, init, policy_opt)
    algorithm.iteration()  # iteration 0 trains the policy twice; time the steady state
    return {"mdgps_iteration_ms": median_ms(algorithm.iteration, max(1, repeats // 2))}


def run_core(repeats: int = 7) -> dict[str, float]:
    """Run the core benchmarks on one thread (numpy/BLAS and torch) and return the figures.

    Returns:
        ``lqr_backward_ms`` (KL-regularised backward pass, T=100, dX=32, dU=7),
        ``lqr_naive_ms`` and ``lqr_speedup_vs_naive`` (a per-step ``np.linalg`` loop, same
        run), ``dynamics_fit_ms`` (20 samples, with the GMM prior's evaluation),
        ``dynamics_prior_eval_ms`` (that evaluation alone: responsibilities of all 20 × 99
        points, per-step moments),
        ``dynamics_prior_update_ms`` (warm-started EM on the 20-sample buffer) and
        ``mdgps_iteration_ms`` (one point-mass MDGPS iteration: 4 conditions × 8 samples,
        1000 Adam steps in the S-step).
    """
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        with threadpool_limits(1):
            rng = np.random.default_rng(0)
            results = _lqr_figures(rng, repeats)
            results.update(_dynamics_figures(rng, repeats))
            results.update(_mdgps_figure(repeats))
    finally:
        torch.set_num_threads(threads)
    return {key: round(value, 3) for key, value in results.items()}
