import numpy as np
import pytest
import torch

from gps.algorithms import AlgorithmConfig, algorithm_names, make_algorithm
from gps.algorithms.mdgps import MDGPS, MDGPSSettings
from gps.algorithms.traj_opt import TrajectoryOptimization
from gps.controllers.initializers import InitLQRConfig, init_lqr
from gps.cost import (
    ActionCost,
    ActionCostConfig,
    EndEffectorCost,
    EndEffectorCostConfig,
    GraspCost,
    GraspCostConfig,
    SumCost,
)
from gps.point_mass import PointMassAgent, PointMassConfig
from gps.policy_opt import TorchPolicyOpt, TorchPolicyOptConfig, mlp
from gps.traj_opt import StepSizeConfig, adapt_step_multiplier
from gps.utils.config import ConfigError, from_dict

REACH = 0.1  # every target must be reached within this distance (starts are ~1 away)


def _task(seed=1, conditions=4):
    rng = np.random.default_rng(seed)
    pairs = lambda: tuple(tuple(v) for v in rng.uniform(-1, 1, (conditions, 2)))  # noqa: E731
    agent = PointMassAgent(PointMassConfig(starts=pairs(), targets=pairs(), T=40))
    cost = SumCost([
        EndEffectorCost(EndEffectorCostConfig(start=0, size=2, w_l2=1.0, w_log=0.1, alpha=1e-2,
                                              ramp="quadratic", final_weight=10.0)),
        ActionCost(ActionCostConfig(w_u=1e-3)),
        GraspCost(GraspCostConfig()),
    ])
    init = [init_lqr(agent.initial_state(m), agent.T, agent.dU, InitLQRConfig())
            for m in range(conditions)]
    return agent, cost, init


def _final_distances(agent, policies):
    rng = np.random.default_rng(0)
    return np.array([np.linalg.norm(agent.sample(p, m, rng, noisy=False).X[-1, :2])
                     for m, p in enumerate(policies)])


def _config(**kwargs):
    # 8 samples: with fewer than dX + dU + 1 = 7 the per-step regression is underdetermined
    # and rests entirely on the prior.
    return AlgorithmConfig(samples_per_condition=8,
                           step=StepSizeConfig(kl_step=1.0, min_step_mult=0.5,
                                               max_step_mult=3.0), **kwargs)


def test_traj_opt_reaches_every_target():
    agent, cost, init = _task()
    algorithm = make_algorithm("traj_opt", agent, cost, _config(), init)
    assert isinstance(algorithm, TrajectoryOptimization)
    start = _final_distances(agent, algorithm.controllers)
    assert np.all(start > 0.3)
    for _ in range(5):
        info = algorithm.iteration()
    assert np.all(_final_distances(agent, algorithm.controllers) < REACH)
    assert np.all(info.success_rate > 0.5)


def _mdgps_final_distances(seed, **config):
    """Final distances of the global policy after 8 MDGPS iterations on ``_task(seed)``."""
    torch.set_num_threads(1)
    agent, cost, init = _task(seed)
    policy_opt = TorchPolicyOpt(TorchPolicyOptConfig(iterations=1000), agent.dO, agent.dU,
                                lambda dO, dU: mlp(dO, dU, hidden=(40, 40)))  # any factory
    algorithm = make_algorithm("mdgps", agent, cost,
                               _config(settings=MDGPSSettings(**config)), init, policy_opt)
    assert isinstance(algorithm, MDGPS)
    policy = policy_opt.policy
    assert np.all(_final_distances(agent, [policy] * agent.conditions) > 0.3)
    for _ in range(8):
        algorithm.iteration()
    return _final_distances(agent, [policy] * agent.conditions)


@pytest.mark.parametrize("seed", [1, 3])
def test_mdgps_global_policy_reaches_every_target(seed):
    distances = _mdgps_final_distances(seed)
    assert np.all(distances < REACH), distances


@pytest.mark.parametrize("seed", [1, pytest.param(2, marks=pytest.mark.slow),
                                  pytest.param(3, marks=pytest.mark.slow)])
def test_mdgps_on_policy_reaches_every_target(seed):
    # After iteration 0 every sample comes from the global policy; same budget as off-policy.
    distances = _mdgps_final_distances(seed, sample_on_policy=True)
    assert np.all(distances < REACH), distances


@pytest.mark.parametrize("settings", [{"linearization": "jacobian"}, {"step_rule": "mc"},
                                      {"step_rule": "fixed"}])
def test_mdgps_variants_reach_every_target(settings):
    distances = _mdgps_final_distances(1, **settings)
    assert np.all(distances < REACH), distances


def test_the_mc_step_rule_takes_one_step_for_every_condition():
    """``mc``: the multiplier from the conditions' mean sample costs, the same for all."""
    torch.set_num_threads(1)
    agent, cost, init = _task(1)
    policy_opt = TorchPolicyOpt(TorchPolicyOptConfig(iterations=300), agent.dO, agent.dU)
    algorithm = make_algorithm("mdgps", agent, cost,
                               _config(settings=MDGPSSettings(step_rule="mc")), init,
                               policy_opt)
    infos = [algorithm.iteration() for _ in range(3)]
    assert all(np.ptp(info.step_mult) == 0 for info in infos)
    assert not np.allclose(infos[-1].step_mult, 1.0)  # it adapted


def test_same_seed_same_result():
    agent, cost, init = _task(conditions=2)
    runs = []
    for _ in range(2):
        algorithm = make_algorithm("traj_opt", agent, cost, _config(), init)
        infos = [algorithm.iteration() for _ in range(2)]
        runs.append((infos[-1].sample_cost, algorithm.controllers[0].K))
    np.testing.assert_array_equal(runs[0][0], runs[1][0])
    np.testing.assert_array_equal(runs[0][1], runs[1][1])


def test_unknown_algorithm_lists_known_names():
    with pytest.raises(ConfigError, match=r"unknown algorithm 'badmmm'.*mdgps.*traj_opt"):
        make_algorithm("badmmm", None, None, _config(), [])
    assert {"mdgps", "traj_opt"} <= set(algorithm_names())


def test_a_broken_algorithm_module_is_named_and_spares_the_others(tmp_path, monkeypatch):
    import gps.algorithms as package
    from gps.algorithms import registry

    (tmp_path / "my_variant.py").write_text("import no_such_dependency\n")
    monkeypatch.setattr(package, "__path__", [*package.__path__, str(tmp_path)])
    monkeypatch.setattr(registry, "_discovered", False)
    monkeypatch.setattr(registry, "_BROKEN", {})
    with pytest.warns(RuntimeWarning, match="gps.algorithms.my_variant failed to import"):
        assert registry.algorithm_class("mdgps").__name__ == "MDGPS"
    with pytest.raises(ConfigError, match=r"my_variant failed to import \(ModuleNotFoundError"):
        registry.algorithm_class("my_variantt")


def test_bad_configs_fail_clearly():
    with pytest.raises(ConfigError, match="kl_step"):
        from_dict(AlgorithmConfig, {"step": {"kl_step": -0.5}})
    with pytest.raises(ConfigError, match="samples_per_condition"):
        from_dict(AlgorithmConfig, {"samples_per_condition": 0})
    with pytest.raises(ConfigError, match="step.kl_stepp"):
        from_dict(AlgorithmConfig, {"step": {"kl_stepp": 1.0}}, source="run.yaml")


def test_wrong_controller_dimensions_fail_clearly():
    agent, cost, init = _task(conditions=2)
    other = init_lqr(np.zeros(6), agent.T, 3, InitLQRConfig())
    with pytest.raises(ValueError, match=r"K must have shape \(T, dU, dX\)"):
        make_algorithm("traj_opt", agent, cost, _config(), [init[0], other])
    with pytest.raises(ValueError, match="one initial controller per condition"):
        make_algorithm("traj_opt", agent, cost, _config(), init[:1])


def test_step_multiplier_follows_predicted_vs_actual():
    config = StepSizeConfig(min_step_mult=0.5, max_step_mult=3.0)
    # Improvement as predicted: ratio pred / (2·max(1e-4, 0)) is huge -> clipped to ×5 -> max.
    assert adapt_step_multiplier(1.0, 10.0, 5.0, 5.0, config) == 3.0
    # Half the predicted improvement: pred / (2·(pred − act)) = 5 / 5 = 1 -> unchanged.
    assert adapt_step_multiplier(1.0, 10.0, 5.0, 7.5, config) == pytest.approx(1.0)
    # Cost got worse: ratio 5 / (2·10) = 0.25.
    assert adapt_step_multiplier(2.0, 10.0, 5.0, 15.0, config) == pytest.approx(0.5)
    assert adapt_step_multiplier(1.0, 10.0, 5.0, 15.0, config) == 0.5  # lower bound
