import numpy as np
import pytest

from gps.cost import (
    ActionCost,
    ActionCostConfig,
    EndEffectorCost,
    EndEffectorCostConfig,
    GraspCost,
    GraspCostConfig,
    SumCost,
    expected_cost,
    quadratic_expansion,
    ramp_weights,
)

T, dX, dU = 5, 12, 3


def _fd_gradient(f, x, h=1e-6):
    grad = np.zeros_like(x)
    for i in range(x.size):
        e = np.zeros_like(x)
        e.flat[i] = h
        grad.flat[i] = (f(x + e) - f(x - e)) / (2 * h)
    return grad


def _eef_cost(**kwargs):
    return EndEffectorCost(EndEffectorCostConfig(start=2, size=9, **kwargs))


@pytest.mark.parametrize("scale", [1e-3, 0.1, 2.0])
def test_end_effector_gradient_matches_finite_differences(scale):
    rng = np.random.default_rng(0)
    cost = _eef_cost(w_l2=10.0, w_log=1.0, alpha=1e-2, ramp="linear", final_weight=3.0)
    X, U = scale * rng.standard_normal((T, dX)), rng.standard_normal((T, dU))
    approx = cost.evaluate(X, U, False)
    for t in range(T):
        def step_cost(x, t=t):
            Xt = X.copy()
            Xt[t] = x
            return cost.evaluate(Xt, U, False).l[t]
        np.testing.assert_allclose(approx.lx[t], _fd_gradient(step_cost, X[t]), rtol=1e-5,
                                   atol=1e-7)
    assert np.allclose(approx.lu, 0) and np.allclose(approx.luu, 0)


def test_end_effector_hessian_is_psd_and_gauss_newton_of_exact():
    rng = np.random.default_rng(1)
    cfg = dict(w_l2=10.0, w_log=1.0, alpha=1e-2)
    cost = _eef_cost(**cfg)
    X, U = 0.05 * rng.standard_normal((T, dX)), rng.standard_normal((T, dU))
    approx = cost.evaluate(X, U, False)
    for t in range(T):
        def grad(x, t=t):
            Xt = X.copy()
            Xt[t] = x
            return cost.evaluate(Xt, U, False).lx[t]
        exact = np.stack([_fd_gradient(lambda x, i=i: grad(x)[i], X[t]) for i in range(dX)])
        assert np.linalg.eigvalsh(approx.lxx[t]).min() >= -1e-12
        # Near the target the exact Hessian of the log term is indefinite ...
        z = X[t, 2:11]
        d2 = z @ z
        dropped = np.zeros((dX, dX))
        dropped[2:11, 2:11] = 4 * cfg["w_log"] * np.outer(z, z) / (d2 + cfg["alpha"]) ** 2
        # ... and the Gauss-Newton Hessian is the exact one without the negative term.
        np.testing.assert_allclose(approx.lxx[t], exact + dropped, rtol=1e-4, atol=1e-4)


def test_end_effector_hessian_exact_on_quadratic_part():
    rng = np.random.default_rng(2)
    cost = _eef_cost(w_l2=3.0, w_log=0.0)
    X, U = rng.standard_normal((T, dX)), rng.standard_normal((T, dU))
    approx = cost.evaluate(X, U, False)
    expected = np.zeros((dX, dX))
    expected[2:11, 2:11] = 6.0 * np.eye(9)
    np.testing.assert_allclose(approx.lxx, np.broadcast_to(expected, (T, dX, dX)))
    np.testing.assert_allclose(approx.l, 3.0 * np.sum(X[:, 2:11] ** 2, axis=1))


def test_end_effector_value_is_equation_one():
    X = np.zeros((T, dX))
    X[:, 2:11] = 0.1
    approx = _eef_cost(w_l2=10.0, w_log=1.0, alpha=1e-5).evaluate(X, np.zeros((T, dU)), False)
    d2 = 9 * 0.01
    np.testing.assert_allclose(approx.l, 10.0 * d2 + np.log(d2 + 1e-5))


def test_action_cost_derivatives():
    rng = np.random.default_rng(3)
    cost = ActionCost(ActionCostConfig(w_u=0.5))
    X, U = rng.standard_normal((T, dX)), rng.standard_normal((T, dU))
    approx = cost.evaluate(X, U, True)
    np.testing.assert_allclose(approx.l, 0.5 * np.sum(U**2, axis=1))
    f = lambda u: 0.5 * u @ u  # noqa: E731
    np.testing.assert_allclose(approx.lu[1], _fd_gradient(f, U[1]), rtol=1e-6)
    np.testing.assert_allclose(approx.luu[1], np.eye(dU))


def test_grasp_cost_final_step_only_from_outcome():
    cost = GraspCost(GraspCostConfig(w_g=2.0))
    X, U = np.ones((T, dX)), np.ones((T, dU))
    success, failure = cost.evaluate(X, U, True), cost.evaluate(X, U, False)
    assert success.l[-1] == -20.0 and failure.l[-1] == 2.0
    assert np.all(success.l[:-1] == 0) and np.all(success.lx == 0) and np.all(success.lxx == 0)


def test_sum_cost_adds_terms():
    rng = np.random.default_rng(4)
    X, U = rng.standard_normal((T, dX)), rng.standard_normal((T, dU))
    terms = [_eef_cost(), ActionCost(ActionCostConfig()), GraspCost(GraspCostConfig())]
    total = SumCost(terms).evaluate(X, U, True)
    parts = [c.evaluate(X, U, True) for c in terms]
    for i, field in enumerate(total):
        np.testing.assert_allclose(field, sum(p[i] for p in parts))


def test_quadratic_expansion_is_exact_for_quadratic_cost():
    rng = np.random.default_rng(5)
    cost = SumCost([_eef_cost(w_log=0.0), ActionCost(ActionCostConfig(w_u=0.3))])
    X, U = rng.standard_normal((4, T, dX)), rng.standard_normal((4, T, dU))
    approxes = [cost.evaluate(x, u, False) for x, u in zip(X, U, strict=True)]
    model = quadratic_expansion(approxes, X, U)
    Xn, Un = rng.standard_normal((T, dX)), rng.standard_normal((T, dU))
    mu = np.concatenate([Xn, Un], axis=1)
    predicted = expected_cost(model, mu, np.zeros((T, dX + dU, dX + dU)))
    np.testing.assert_allclose(predicted, cost.evaluate(Xn, Un, False).l, rtol=1e-10)


def test_ramps():
    np.testing.assert_allclose(ramp_weights(4, "linear", 5.0), [0.25, 0.5, 0.75, 5.0])
    np.testing.assert_allclose(ramp_weights(3, "final_only", 2.0), [0, 0, 2.0])


@pytest.mark.parametrize("kwargs, field", [({"start": -1}, "start"), ({"size": 0}, "size"),
                                           ({"alpha": 0.0}, "alpha"), ({"w_l2": -1.0}, "w_l2")])
def test_bad_cost_config_names_field(kwargs, field):
    with pytest.raises(ValueError, match=field):
        EndEffectorCostConfig(**kwargs)


def test_slice_outside_state_fails():
    with pytest.raises(ValueError, match="does not fit"):
        EndEffectorCost(EndEffectorCostConfig(start=8, size=9)).evaluate(
            np.zeros((T, dX)), np.zeros((T, dU)), False)
