"""Where MDGPS's stage 2 loses ground: per iteration, the figures behind each hypothesis.

Runs stage 1 of a run config as ``gps train`` does (cached in the output folder), then stage 2
with the algorithm instrumented, and writes one JSON line per stage-2 iteration with, per
condition:

- ``sample_cost`` and ``sample_success`` of the iteration's samples (the local controllers'),
  and ``policy_success``: the CNN's noise-free rollouts after the iteration;
- ``kl_controller_policy``: the mean over the samples of ``Σ_t KL(p_t ‖ π_t)`` between the new
  local controller and the CNN's own Gaussian at the samples' observations, beside the bound
  ``eps`` its C-step was given (MDGPS keeps them close; a large gap says the S-step does not
  follow);
- ``linearization_error_in_sample`` / ``_held_out``: the mean Mahalanobis distance
  ``‖π̄(x) − μ(o)‖`` in the policy's covariance between the CNN after the iteration and its
  linearisation fitted on this iteration's samples, on those samples and on the *next*
  iteration's (held out from the fit); ``policy_change_on_new_samples``: the same distance
  between the CNN before and after the next iteration's S-steps;
- ``stale_prior_kl``: ``Σ_t KL`` between the linearisation with the policy prior as fitted
  (its buffer holds earlier iterations' CNN outputs) and one whose prior is refitted on the
  current CNN's outputs at the same buffered observations;
- ``step``: the predicted and actual improvements behind the next step multiplier, and the
  multiplier;
- ``cost_by_phase``: the samples' mean cost over steps 0-49, 50-89 and 90-99 (approach,
  descent, grasp).

Usage: ``python -m experiments.mdgps_diagnostics [CONFIG] --iterations 6 --out DIR
[--set key=value ...]``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import pickle
from pathlib import Path
from typing import Any

import numpy as np
from threadpoolctl import threadpool_limits

from envs.world import GraspWorld
from gps.algorithms.base import expected_total_cost
from gps.algorithms.global_policy import GlobalPolicyAlgorithm
from gps.controllers.linear_gaussian import LinearGaussianController
from gps.dynamics.prior import GMMPrior
from gps.policy_opt.linearization import linearize_policy, policy_points
from gps.sample import SampleList
from gps.traj_opt.kl import sample_kl_divergence
from gps.utils.numerics import flush_denormals, torch_threads
from pipelines.visuomotor.config import load_run_config
from pipelines.visuomotor.evaluate import evaluate_policy
from pipelines.visuomotor.train import make_stage_algorithm, setup_training

STRENGTHS = (1.0, 10.0, 100.0)
"""Policy-prior strengths whose linearisations are compared in and out of sample."""


def _policy_gaussian(policy: Any, samples: SampleList) -> tuple[np.ndarray, np.ndarray]:
    mu, _ = policy.prob(samples.obs)
    return mu, np.linalg.inv(policy.pol_covar)


def _kl_to_policy(controller: LinearGaussianController, samples: SampleList,
                  policy: Any) -> float:
    """Mean over samples of ``Σ_t KL(p_t(·|x) ‖ N(μ(o), Σ_π))``."""
    mu, prec = _policy_gaussian(policy, samples)
    gap = controller.mean_actions(samples.X) - mu
    mean_term = np.einsum("nti,ij,ntj->nt", gap, prec, gap).mean(axis=0)
    trace = np.einsum("ij,tji->t", prec, controller.pol_covar)
    logdet = (np.linalg.slogdet(policy.pol_covar)[1]
              - 2.0 * np.log(np.diagonal(controller.chol_pol_covar, axis1=1, axis2=2)).sum(1))
    return float(np.sum(0.5 * (trace + mean_term - controller.dU + logdet)))


def _linearization_error(reference: LinearGaussianController, samples: SampleList,
                         policy: Any) -> float:
    mu, prec = _policy_gaussian(policy, samples)
    gap = reference.mean_actions(samples.X) - mu
    return float(np.sqrt(np.einsum("nti,ij,ntj->nt", gap, prec, gap)).mean())


def _cost_by_phase(costs: np.ndarray) -> list[float]:
    return [float(costs[:, a:b].sum(axis=1).mean()) for a, b in ((0, 50), (50, 90), (90, 100))]


def run(config_name: str, overrides: list[str], iterations: int, out: Path,
        policy_trials: int = 10) -> None:
    """Stage 1 (cached in ``out``), then ``iterations`` of stage 2 with the diagnostics."""
    flush_denormals()
    out.mkdir(parents=True, exist_ok=True)
    config, _ = load_run_config(config_name, [*overrides, f"stage2.iterations={iterations}"])
    with torch_threads(config.torch_threads or None), \
            threadpool_limits(limits=1, user_api="blas"):
        world = GraspWorld(config.world, config.conditions())
        setup = setup_training(config, world)
        stage1 = out / "stage1.pkl"
        if stage1.exists():
            controllers, priors = pickle.loads(stage1.read_bytes())
        else:
            algorithm = make_stage_algorithm(config, 0, setup.state_agent, setup, setup.initial)
            for _ in range(config.stage1.iterations):
                info = algorithm.iteration()
                print("stage1", info.success_rate.round(2).tolist(), flush=True)
                if info.success_rate.min() >= (config.stage1.target_success or 2.0):
                    break
            controllers, priors = algorithm.controllers, algorithm.dynamics_priors
            stage1.write_bytes(pickle.dumps((controllers, priors)))
        algorithm = make_stage_algorithm(config, 1, setup.image_agent, setup, controllers)
        assert isinstance(algorithm, GlobalPolicyAlgorithm), "stage 2 must train the CNN"
        algorithm.dynamics_priors = priors
        policy = setup.policy_opt.policy
        captured: dict[str, Any] = {}
        collect, references = algorithm._collect, algorithm._references

        def capture_collect() -> list[SampleList]:
            captured["samples"] = collect()
            return captured["samples"]

        def capture_references(samples: Any) -> list[LinearGaussianController]:
            captured["references"] = references(samples)
            return captured["references"]

        adapted = algorithm._adapted_step

        def capture_step(m: int, reference: LinearGaussianController, fit: Any) -> float:
            prev_ref, prev_fit = algorithm._previous[m]
            captured.setdefault("step", []).append({
                "previous": expected_total_cost(prev_ref, prev_fit),
                "predicted": expected_total_cost(algorithm.controllers[m], prev_fit),
                "actual": expected_total_cost(reference, fit)})
            return adapted(m, reference, fit)

        algorithm._collect = capture_collect  # type: ignore[method-assign]
        algorithm._references = capture_references  # type: ignore[method-assign]
        algorithm._adapted_step = capture_step  # type: ignore[method-assign]
        buffers: list[list[SampleList]] = [[] for _ in setup.initial]
        previous: dict[str, Any] | None = None
        lines = []
        for it in range(iterations):
            captured.pop("step", None)
            info = algorithm.iteration()
            samples, refs = captured["samples"], captured["references"]
            M = len(samples)
            row: dict[str, Any] = {"iteration": it, "sample_cost": info.sample_cost.tolist(),
                                   "sample_success": info.success_rate.tolist(),
                                   "step_mult_used": info.step_mult.tolist(),
                                   "kl": info.kl.tolist(), "eta": info.eta.tolist()}
            fits = algorithm._previous
            row["cost_by_phase"] = [_cost_by_phase(f.sample_costs) for _, f in fits]
            row["kl_controller_policy"] = [
                _kl_to_policy(algorithm.controllers[m], samples[m], policy) for m in range(M)]
            row["eps"] = [config.stage2.step.kl_step * m * config.world.episode_steps
                          for m in info.step_mult]
            row["stale_prior_kl"] = []
            for m in range(M):
                prior = algorithm.policy_priors[m]
                buffers[m] = (buffers[m] + [samples[m]])[-2:]
                if prior is None:
                    continue
                assert isinstance(prior, GMMPrior)
                # the prior as MDGPS fits it (earlier CNNs' outputs in its buffer) against one
                # fitted to the current CNN at the same buffered observations
                fresh = GMMPrior(prior.config)
                for old in buffers[m]:
                    fresh.update(policy_points(old.X, policy.prob(old.obs)[0]))
                mu, sigma = policy.prob(samples[m].obs)
                stale_lin = linearize_policy(samples[m].X, mu, sigma.mean(axis=0), prior)
                fresh_lin = linearize_policy(samples[m].X, mu, sigma.mean(axis=0), fresh)
                row["stale_prior_kl"].append(float(sample_kl_divergence(
                    stale_lin, fresh_lin, samples[m].X).sum()))
                row.setdefault("stale_fit_error", []).append(
                    _linearization_error(stale_lin, samples[m], policy))
                row.setdefault("fresh_fit_error", []).append(
                    _linearization_error(fresh_lin, samples[m], policy))
            regression = all(p is not None for p in algorithm.policy_priors)
            if previous is not None and regression:
                for strength in STRENGTHS:
                    row[f"linearization_error_held_out_strength{strength:g}"] = [
                        _linearization_error(previous["final_fit"][strength][m], samples[m],
                                             previous["policy_mu"]) for m in range(M)]
                row["policy_change_on_new_samples"] = [
                    _linearization_error(_mean_as_controller(previous["policy_mu"], samples[m]),
                                         samples[m], policy) for m in range(M)]
            row["teacher_covariance_trace"] = [
                float(np.trace(c.pol_covar, axis1=1, axis2=2).mean())
                for c in algorithm.controllers]
            row["policy_covariance_trace"] = float(np.trace(policy.pol_covar))
            noise_free = [setup.state_agent.sample(c, m, np.random.default_rng(0), noisy=False)
                          for m, c in enumerate(algorithm.controllers)]
            row["teacher_noise_free_cost"] = [
                float(algorithm.cost.evaluate(s.X, s.U, s.success).l.sum()) for s in noise_free]
            row["teacher_noise_free_success"] = [bool(s.success) for s in noise_free]
            results = evaluate_policy(policy, setup.image_agent, policy_trials,
                                      config.placement, progress=False,
                                      seed=int(np.random.SeedSequence([config.seed, 99, it])
                                               .generate_state(1)[0]))
            row["policy_success"] = [c["success_rate"] for c in results["conditions"]]
            if "step" in captured:
                row["step"] = captured["step"]
            final_fit: dict[float, list[LinearGaussianController]] = {}
            for strength in STRENGTHS if regression else ():
                final_fit[strength] = []
                for m in range(M):
                    prior = algorithm.policy_priors[m]
                    assert prior is not None
                    fitted = GMMPrior(dataclasses.replace(prior.config, strength=strength))
                    for old in buffers[m]:
                        fitted.update(policy_points(old.X, policy.prob(old.obs)[0]))
                    mu, sigma = policy.prob(samples[m].obs)
                    final_fit[strength].append(
                        linearize_policy(samples[m].X, mu, sigma.mean(axis=0), fitted))
                row[f"linearization_error_in_sample_strength{strength:g}"] = [
                    _linearization_error(final_fit[strength][m], samples[m], policy)
                    for m in range(M)]
            previous = {"references": refs, "policy_mu": _Frozen(policy, samples),
                        "final_fit": final_fit}
            lines.append(row)
            print(json.dumps(row), flush=True)
            (out / "diagnostics.jsonl").write_text("".join(json.dumps(r) + "\n" for r in lines))
        world.close()


def _mean_as_controller(policy: Any, samples: SampleList) -> Any:
    """An object whose ``mean_actions(X)`` are ``policy``'s means at ``samples``' observations."""
    class _Means:
        @staticmethod
        def mean_actions(X: np.ndarray) -> np.ndarray:
            return policy.prob(samples.obs)[0]
    return _Means()


class _Frozen:
    """The CNN's Gaussian as it was after an iteration, for later held-out samples."""

    def __init__(self, policy: Any, samples: list[SampleList]):
        import copy

        self.network = copy.deepcopy(policy.network)
        self.obs_mean, self.obs_std = policy.obs_mean.copy(), policy.obs_std.copy()
        self.pol_covar = policy.pol_covar.copy()
        self.dO, self.dU = policy.dO, policy.dU

    def prob(self, obs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        import torch

        flat = ((obs - self.obs_mean) / self.obs_std).reshape(-1, self.dO)
        with torch.no_grad():
            out = self.network(torch.as_tensor(flat, dtype=torch.float32)).double().numpy()
        mu = out.reshape(*obs.shape[:-1], self.dU)
        return mu, np.broadcast_to(self.pol_covar, (*mu.shape, self.dU))


def main() -> None:
    """Command line: see the module docstring."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("config", nargs="?", default="sphere_cylinder_cube")
    parser.add_argument("--iterations", type=int, default=6)
    parser.add_argument("--out", type=Path, default=Path("runs/mdgps_diagnostics"))
    parser.add_argument("--set", action="append", default=[])
    args = parser.parse_args()
    run(args.config, args.set, args.iterations, args.out)


if __name__ == "__main__":
    main()
