"""The KL of the C-step stays a divergence when the trajectory covariance is ill-conditioned.

On the Baxter task the eef entries of the state are functions of the joint angles, so the
state covariance is singular, and a weakly constrained controller can blow it up by ~30
orders of magnitude under an unstable fitted model. A KL computed with plain quadratic forms
then came out hugely negative, the η search took the constraint for inactive and the C-step
diverged; these tests pin the fix.
"""

import numpy as np

from gps.controllers import LinearGaussianController
from gps.traj_opt import kl_divergence


def _controller(rng, T, dU, dX, scale):
    K = rng.normal(size=(T, dU, dX))
    k = rng.normal(size=(T, dU))
    A = rng.normal(size=(T, dU, dU))
    return LinearGaussianController(K, k, scale * (A @ np.swapaxes(A, 1, 2) + np.eye(dU)))


def test_kl_is_nonnegative_for_huge_singular_state_covariance():
    rng = np.random.default_rng(0)
    T, dU, dX = 20, 3, 8
    ref = _controller(rng, T, dU, dX, 1.0)
    B = rng.normal(size=(T, dX + dU, 4)) * 1e15  # rank 4 of 11, entries ~1e30
    sigma = B @ np.swapaxes(B, 1, 2)
    # the gains differ only along directions the state never takes (the null space of
    # sigma_x), so the exact spread term is 0 and rounding decides its sign
    null = np.linalg.svd(np.swapaxes(B[:, :dX], 1, 2))[2][:, 4:]  # (T, dX - 4, dX)
    dK = rng.normal(size=(T, dU, dX - 4)) @ null
    new = LinearGaussianController(ref.K + dK, ref.k, 0.5 * ref.pol_covar)
    kl = kl_divergence(np.zeros((T, dX + dU)), sigma, new, ref)
    assert np.all(kl >= 0)


def test_kl_of_a_controller_to_itself_is_zero_even_then():
    rng = np.random.default_rng(1)
    T, dU, dX = 10, 2, 6
    c = _controller(rng, T, dU, dX, 1.0)
    B = rng.normal(size=(T, dX + dU, 3)) * 1e12
    kl = kl_divergence(np.zeros((T, dX + dU)), B @ np.swapaxes(B, 1, 2), c, c)
    np.testing.assert_allclose(kl, 0.0, atol=1e-9)
