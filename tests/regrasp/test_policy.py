import copy

import numpy as np
import pytest

from envs.regrasp_world import NOMINAL_ROTATION, hand_position_error
from gps.reps import value_features
from regrasp.config import REPSRunConfig
from regrasp.policy import (
    GraspOutcome,
    LinearRegraspPolicy,
    MixtureRegraspPolicy,
    SearchState,
    learn_policy,
    policy_from_state_dict,
    regrasp_reward,
)


def test_reward_levels():
    phi = np.zeros(5)
    assert regrasp_reward(GraspOutcome(phi, False, True)) == 0.0
    assert regrasp_reward(GraspOutcome(phi, True, False)) == 0.5
    assert regrasp_reward(GraspOutcome(phi, True, True)) == 1.0


@pytest.mark.parametrize("exploration", ["parameter", "action"])
def test_reps_learns_a_toy_regrasp(exploration):
    """Features reveal the hand-frame grasp error (as touch does), whatever the yaw; the
    grasp holds when the error across the fingers is small. A search that adjusted grasps in
    the world frame would need the yaw, which the features do not carry."""
    rng = np.random.default_rng(0)
    scale = np.array([0.01, 0.01, 0.01, 0.2, 0.2, 0.5])

    def grasp(offsets, regrasp):
        out = []
        for offset in offsets:
            hand = hand_position_error(offset) / scale[:3]
            err = abs(hand[0])  # hand x decides; the other errors are harmless
            phi = np.array([*hand, offset[3] / scale[3], offset[4] / scale[4]])
            out.append(GraspOutcome(phi, bool(err < 1.0), bool(err < 0.5)))
        return out

    def random_grasps(n):
        o = rng.normal(0, scale, size=(n, 6))
        o[:, 3:5] = 0.0
        return o

    init = (0.005, 0.005, 0.005, 0.01, 0.01, 0.01)
    cfg = REPSRunConfig(updates=6, samples_per_update=100, init_std=init,
                        exploration=exploration)
    policy, curve = learn_policy(grasp, random_grasps, cfg, np.random.default_rng(1))
    assert len(curve) == 6
    assert np.mean(curve[-2:]) > curve[0] + 0.2
    assert policy.W[0, 0] < 0  # the learned map undoes the x error (its ideal is −scale[0])
    assert policy.exploration == exploration
    assert policy.cov.shape == ((6, 6) if exploration == "action" else (30, 30))


@pytest.mark.parametrize(("exploration", "reuse"), [("parameter", 1), ("action", 1),
                                                      ("action", 3)])
def test_a_search_resumed_from_its_checkpoint_ends_where_an_unbroken_one_does(exploration,
                                                                              reuse):
    scale = np.array([0.01, 0.01, 0.01, 0.2, 0.2, 0.5])

    def grasp(offsets, regrasp):
        return [GraspOutcome((o / scale)[:5], bool(abs(o[0] / scale[0]) < 1.0),
                             bool(abs(o[0] / scale[0]) < 0.5)) for o in offsets]

    def run(updates, start=None, rngs=None):
        grasp_rng, policy_rng = rngs or (np.random.default_rng(5), np.random.default_rng(6))
        saved = []

        def checkpoint(state):  # what train_object writes: the state and the generators
            saved.append((copy.deepcopy(state), grasp_rng.bit_generator.state,
                          policy_rng.bit_generator.state))

        cfg = REPSRunConfig(updates=updates, samples_per_update=40,
                            init_std=(0.005, 0.005, 0.005, 0.01, 0.01, 0.01),
                            exploration=exploration, reuse=reuse)
        result = learn_policy(grasp, lambda n: grasp_rng.normal(0, scale, (n, 6)), cfg,
                              policy_rng, start=start, checkpoint=checkpoint)
        return result, saved

    (whole, whole_curve), _ = run(4)
    _, saved = run(2)  # "killed" after two updates
    state, grasp_state, policy_state = saved[-1]
    assert len(state.batches) == min(reuse - 1, 2)
    grasp_rng, policy_rng = np.random.default_rng(), np.random.default_rng()
    grasp_rng.bit_generator.state, policy_rng.bit_generator.state = grasp_state, policy_state
    (resumed, resumed_curve), _ = run(4, start=state, rngs=(grasp_rng, policy_rng))
    assert resumed_curve == whole_curve and len(whole_curve) == 4
    np.testing.assert_array_equal(resumed.mean, whole.mean)
    np.testing.assert_array_equal(resumed.cov, whole.cov)
    if reuse > 1:  # without its batches the same start fits less and ends elsewhere
        with pytest.raises(ValueError, match="reps.reuse=3"):
            run(4, start=state._replace(batches=()))


@pytest.mark.parametrize("exploration", ["parameter", "action"])
def test_a_reusing_update_is_the_one_step_fit_of_its_last_batches(exploration):
    """With reuse=3, update 3's policy is the single REPS step on batches 1-3 together, and
    the state keeps the last two batches only."""
    rng = np.random.default_rng(0)

    def grasp(offsets, regrasp):
        return [GraspOutcome(rng.normal(size=5), bool(o[0] < 0), bool(o[0] < -0.005))
                for o in offsets]

    cfg = REPSRunConfig(updates=3, samples_per_update=30, exploration=exploration, reuse=3)
    saved: list = []
    learn_policy(grasp, lambda n: rng.normal(0, 0.01, (n, 6)), cfg, np.random.default_rng(1),
                 checkpoint=lambda state: saved.append(copy.deepcopy(state)))
    assert [len(s.batches) for s in saved] == [1, 2, 2]
    first, second, third = saved[0].batches[0], *saved[2].batches
    np.testing.assert_array_equal(saved[1].batches[1].samples, second.samples)
    fit = [np.concatenate(parts) for parts in zip(first, second, third, strict=True)]
    ridge = cfg.min_std**2 * np.diag(LinearRegraspPolicy.initial(
        5, cfg.init_std, exploration).cov)
    expected = saved[1].policy.updated(*fit, cfg.epsilon, ridge)
    np.testing.assert_allclose(saved[2].policy.mean, expected.mean, rtol=1e-12)
    np.testing.assert_allclose(saved[2].policy.cov, expected.cov, rtol=1e-12)
    alone = saved[1].policy.updated(*third, cfg.epsilon, ridge)  # what reuse=1 would fit
    assert not np.allclose(alone.mean, expected.mean)
    with pytest.raises(ValueError, match="reps.reuse must be >= 1"):
        REPSRunConfig(reuse=0)


@pytest.mark.parametrize("exploration", ["parameter", "action"])
def test_a_baseline_update_weighs_the_batch_against_its_value_features(exploration):
    """reps.baseline: the update is the contextual REPS step with the value features of the
    batch's policy inputs, which differs from the plain step on the same batch."""
    rng = np.random.default_rng(0)

    def grasp(offsets, regrasp):
        return [GraspOutcome(rng.normal(size=7), bool(o[0] < 0), bool(o[0] < -0.005))
                for o in offsets]

    # reuse 2 keeps the batch in the state; its first fit reads that batch alone
    cfg = REPSRunConfig(updates=1, samples_per_update=40, exploration=exploration,
                        baseline="quadratic", reuse=2)
    saved: list = []
    learn_policy(grasp, lambda n: rng.normal(0, 0.01, (n, 6)), cfg, np.random.default_rng(1),
                 checkpoint=lambda state: saved.append(state))
    policy, batch = saved[0].policy, saved[0].batches[0]
    start = LinearRegraspPolicy.initial(5, cfg.init_std, exploration)
    ridge = cfg.min_std**2 * np.diag(start.cov)
    features = value_features(batch.phis[:, :5], "quadratic")
    expected = start.updated(*batch, cfg.epsilon, ridge, features)
    np.testing.assert_allclose(policy.mean, expected.mean, rtol=1e-12)
    plain = start.updated(*batch, cfg.epsilon, ridge)
    assert not np.allclose(plain.mean, expected.mean)
    with pytest.raises(ValueError, match="reps.baseline"):
        REPSRunConfig(baseline="cubic")


def test_a_mean_prior_update_is_the_fit_shrunk_towards_the_map_it_starts_from():
    """reps.mean_prior: update 2's map is the REPS step on its batches with update 1's map as
    the regression's prior, and lies between that map and the plain step's; the config
    refuses it where there is no single map to shrink towards."""
    rng = np.random.default_rng(0)

    def grasp(offsets, regrasp):
        return [GraspOutcome(rng.normal(size=5), bool(o[0] < 0), bool(o[0] < -0.005))
                for o in offsets]

    cfg = REPSRunConfig(updates=2, samples_per_update=40, exploration="action", reuse=2,
                        mean_prior=1.5)
    saved: list = []
    learn_policy(grasp, lambda n: rng.normal(0, 0.01, (n, 6)), cfg, np.random.default_rng(1),
                 checkpoint=lambda state: saved.append(copy.deepcopy(state)))
    before, after = saved[0].policy, saved[1].policy
    ridge = cfg.min_std**2 * np.diag(LinearRegraspPolicy.initial(5, cfg.init_std,
                                                                 "action").cov)
    # reuse 2: update 2 fits both batches (and keeps them in the states)
    fit = [np.concatenate(parts)
           for parts in zip(saved[0].batches[0], saved[1].batches[0], strict=True)]
    expected = before.updated(*fit, cfg.epsilon, ridge, mean_prior=1.5)
    np.testing.assert_allclose(after.mean, expected.mean, rtol=1e-12)
    plain = before.updated(*fit, cfg.epsilon, ridge)
    # the whitened-ish inputs make the prior fit about (plain + 1.5 before) / 2.5
    between = (plain.mean + 1.5 * before.mean) / 2.5
    assert np.linalg.norm(after.mean - between) < 0.3 * np.linalg.norm(plain.mean - before.mean)
    with pytest.raises(ValueError, match="reps.mean_prior"):
        REPSRunConfig(mean_prior=1.0)  # parameter exploration
    with pytest.raises(ValueError, match="reps.mean_prior"):
        REPSRunConfig(mean_prior=1.0, exploration="action", modes=2)
    with pytest.raises(ValueError, match="reps.mean_prior must be >= 0"):
        REPSRunConfig(mean_prior=-1.0, exploration="action")


def test_a_search_does_not_resume_with_the_other_exploration():
    cfg = REPSRunConfig(updates=2, exploration="action")
    start = SearchState(LinearRegraspPolicy.initial(5, cfg.init_std, "parameter"), [0.1])
    with pytest.raises(ValueError, match="parameter-exploring"):
        learn_policy(lambda o, r: [], lambda n: np.zeros((n, 6)), cfg,
                     np.random.default_rng(0), start=start)
    with pytest.raises(ValueError, match="exploration"):
        REPSRunConfig(exploration="weights")


def test_only_the_affine_policy_learns_a_constant_correction():
    """Every grasp misses by the same 1 cm in the hand frame and the features are noise:
    the remedy is a constant adjustment, which the seed's linear map of zero-mean features
    cannot output and the bias column can."""
    rng = np.random.default_rng(0)
    miss = 0.01

    def grasp(offsets, regrasp):
        err = hand_position_error(offsets)[:, 0]
        return [GraspOutcome(rng.normal(size=5), bool(abs(e) < 0.004), bool(abs(e) < 0.004))
                for e in err]

    def random_grasps(n):  # the hand's own x is off by `miss`, nothing else
        o = np.zeros((n, 6))
        o[:, :3] = NOMINAL_ROTATION @ [miss, 0.0, 0.0]
        return o

    curves, policies = {}, {}
    for bias in (False, True):
        cfg = REPSRunConfig(updates=6, samples_per_update=100, exploration="action",
                            init_std=(0.003, 0.003, 0.003, 0.001, 0.001, 0.001), bias=bias)
        policies[bias], curves[bias] = learn_policy(grasp, random_grasps, cfg,
                                                    np.random.default_rng(1))
    assert np.mean(curves[True][-2:]) > 0.8 > 0.3 > np.mean(curves[False][-2:])
    assert policies[True].W.shape == (6, 6) and policies[False].W.shape == (6, 5)
    assert policies[True].W[0, -1] == pytest.approx(-miss, abs=0.003)  # undoes the miss


@pytest.mark.parametrize("exploration", ["parameter", "action"])
def test_an_affine_policy_acts_saves_and_resumes_as_itself(exploration):
    policy = LinearRegraspPolicy.initial(5, (0.003,) * 6, exploration, bias=True)
    policy.mean[:] = np.arange(36.0)
    phi = np.arange(7.0)  # extra features beyond the 5 are ignored
    W = np.arange(36.0).reshape(6, 6)
    np.testing.assert_allclose(policy.act(phi), W[:, :5] @ phi[:5] + W[:, 5])
    if exploration == "parameter":
        assert policy.cov.shape == (36, 36)
    again = LinearRegraspPolicy.from_state_dict(policy.state_dict())
    assert again.bias and again.components == 5
    np.testing.assert_allclose(again.act(phi[None]), policy.act(phi)[None])
    cfg = REPSRunConfig(updates=2, exploration=exploration)  # bias=False
    with pytest.raises(ValueError, match="bias"):
        learn_policy(lambda o, r: [], lambda n: np.zeros((n, 6)), cfg,
                     np.random.default_rng(0), start=SearchState(policy, [0.1]))


def _turn_search(modes: int, seed: int) -> list[float]:
    """The box's diagonal in miniature: grasps start near ±45° of yaw, hold within 0.3 rad of
    a quarter turn, and the features are noise; a turn of +45° or −45° recovers every one."""
    rng = np.random.default_rng(seed)

    def grasp(offsets, regrasp):
        y = np.mod(offsets[:, 5], np.pi / 2)
        ok = np.minimum(y, np.pi / 2 - y) < 0.3
        return [GraspOutcome(rng.normal(size=5), bool(o), bool(o)) for o in ok]

    def random_grasps(n):
        o = np.zeros((n, 6))
        o[:, 5] = np.pi / 4 * rng.choice([-1, 1], n) + rng.normal(0, 0.1, n)
        return o

    cfg = REPSRunConfig(updates=8, samples_per_update=100, exploration="action", bias=True,
                        init_std=(0.001, 0.001, 0.001, 0.001, 0.001, 0.15), modes=modes)
    return learn_policy(grasp, random_grasps, cfg, np.random.default_rng(seed + 1))[1]


def test_a_two_mode_policy_learns_the_turn_one_gaussian_averages_away():
    final = {m: np.mean([np.mean(_turn_search(m, seed)[-2:]) for seed in range(4)])
             for m in (1, 2)}
    assert final[2] > 0.65 and final[2] > final[1] + 0.15


def test_a_mixture_policy_acts_saves_and_resumes_as_itself():
    policy = MixtureRegraspPolicy.initial(2, 5, (0.003,) * 6, True, np.random.default_rng(0))
    assert not np.allclose(policy.modes[0].W, policy.modes[1].W)  # the modes start apart
    policy.weights[:] = [0.3, 0.7]
    for mode, turn in zip(policy.modes, (-1.0, 1.0), strict=True):
        mode.W[5, -1] = turn  # the yaw constants, a turn either way (W is a view of mean)
    phi = np.arange(7.0)
    np.testing.assert_allclose(policy.act(phi), policy.modes[1].act(phi))
    again = policy_from_state_dict(policy.state_dict())
    assert isinstance(again, MixtureRegraspPolicy) and again.bias and again.components == 5
    np.testing.assert_allclose(again.weights, policy.weights)
    np.testing.assert_allclose(again.act(phi), policy.act(phi))
    draws = np.array([again.explore(phi, np.random.default_rng(i))[0] for i in range(400)])
    for mode, share in zip(again.modes, (0.3, 0.7), strict=True):  # one mode per draw
        near = np.abs(draws[:, 5] - mode.act(phi)[5]) < 0.7
        assert near.mean() == pytest.approx(share, abs=0.07)
    with pytest.raises(ValueError, match="mode"):
        learn_policy(lambda o, r: [], lambda n: np.zeros((n, 6)),
                     REPSRunConfig(updates=2, exploration="action", bias=True),
                     np.random.default_rng(0), start=SearchState(policy, [0.1]))
    with pytest.raises(ValueError, match="reps.modes=2 needs reps.exploration='action'"):
        REPSRunConfig(modes=2)
