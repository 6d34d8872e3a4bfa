"""The filter steps against the closed-form Kalman answer on linear-Gaussian problems."""

import numpy as np
import pytest
from scipy.linalg import expm

from armtrack.estimation.dynamics import N_STATE, Dynamics
from armtrack.estimation.filter import Gaussian, information_update, predict, update


def _random_problem(rng: np.random.Generator, n: int = 6, m: int = 40):
    a = rng.normal(size=(n, n))
    prior = Gaussian(rng.normal(size=n), a @ a.T + n * np.eye(n))
    h = rng.normal(size=(m, n))
    r_var = rng.uniform(0.1, 2.0, size=m)
    z = rng.normal(size=m)
    return prior, h, r_var, z


def _closed_form(prior: Gaussian, h, r_var, z):
    s = h @ prior.cov @ h.T + np.diag(r_var)
    k = prior.cov @ h.T @ np.linalg.inv(s)
    innov = z - h @ prior.mean
    return (
        prior.mean + k @ innov,
        (np.eye(len(prior.mean)) - k @ h) @ prior.cov,
        innov @ np.linalg.solve(s, innov),
    )


def test_update_matches_closed_form():
    rng = np.random.default_rng(1)
    prior, h, r_var, z = _random_problem(rng)
    mean, cov, nis = _closed_form(prior, h, r_var, z)
    got = update(prior, z, h, np.diag(r_var))
    assert got.ok
    np.testing.assert_allclose(got.state.mean, mean, rtol=1e-9, atol=1e-10)
    np.testing.assert_allclose(got.state.cov, cov, rtol=1e-8, atol=1e-10)
    assert got.nis == pytest.approx(nis, rel=1e-9)
    np.testing.assert_array_equal(got.state.cov, got.state.cov.T)


def test_information_update_matches_closed_form():
    rng = np.random.default_rng(2)
    prior, h, r_var, z = _random_problem(rng)
    mean, cov, nis = _closed_form(prior, h, r_var, z)
    got = information_update(prior, z - h @ prior.mean, h, 1.0 / r_var)
    np.testing.assert_allclose(got.state.mean, mean, rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose(got.state.cov, cov, rtol=1e-7, atol=1e-10)
    assert got.nis == pytest.approx(nis, rel=1e-7)
    assert np.all(np.linalg.eigvalsh(got.state.cov) > 0)


def test_information_update_relinearised_is_the_same_linear_answer():
    """For a linear measurement, linearising at any point gives the same posterior (IEKF form)."""
    rng = np.random.default_rng(3)
    prior, h, r_var, y = _random_problem(rng)
    x_i = prior.mean + rng.normal(size=len(prior.mean))
    mean, _, _ = _closed_form(prior, h, r_var, y)
    got = information_update(prior, y - h @ x_i, h, 1.0 / r_var, linearised_at=x_i)
    np.testing.assert_allclose(got.state.mean, mean, rtol=1e-8, atol=1e-10)


def test_zero_weights_leave_the_prior():
    rng = np.random.default_rng(4)
    prior, h, r_var, z = _random_problem(rng)
    got = information_update(prior, z, h, np.zeros_like(r_var))
    np.testing.assert_allclose(got.state.mean, prior.mean, atol=1e-12)
    np.testing.assert_allclose(got.state.cov, prior.cov, rtol=1e-9)


def test_singular_prior_is_a_value_not_an_exception():
    prior = Gaussian(np.zeros(3), np.zeros((3, 3)))
    got = information_update(prior, np.ones(2), np.ones((2, 3)), np.ones(2))
    assert not got.ok
    assert got.state is prior


def test_kalman_filter_tracks_a_constant_velocity_target():
    """A scalar-observed constant-velocity track: the filter's error matches its own covariance."""
    rng = np.random.default_rng(5)
    dyn = Dynamics(accel_density=2.0)
    dt = 1 / 30
    f, q = dyn.transition(dt), dyn.process_cov(dt)
    x = np.zeros(N_STATE)
    x[4] = 1.0
    est = Gaussian(np.zeros(N_STATE), np.eye(N_STATE))
    h = np.zeros((4, N_STATE))
    h[:, :4] = np.eye(4)
    errs = []
    for _ in range(600):
        x = f @ x + rng.multivariate_normal(np.zeros(N_STATE), q + 1e-15 * np.eye(N_STATE))
        z = h @ x + rng.normal(scale=0.01, size=4)
        est = predict(est, f, q)
        est = update(est, z, h, 1e-4 * np.eye(4)).state
        errs.append((x - est.mean)[4] ** 2 / est.cov[4, 4])
    # normalised estimation error squared of the velocity averages to 1 for a consistent filter
    assert 0.7 < np.mean(errs[100:]) < 1.4


def test_process_noise_is_the_exact_discretisation():
    dyn = Dynamics(accel_density=3.0, velocity_damping=0.0)
    q = dyn.process_cov(0.1)
    assert q[0, 0] == pytest.approx(3.0 * 0.1**3 / 3)
    assert q[0, 4] == pytest.approx(3.0 * 0.1**2 / 2)
    assert q[4, 4] == pytest.approx(3.0 * 0.1)
    np.testing.assert_allclose(dyn.transition(0.1)[:4, 4:8], 0.1 * np.eye(4))


@pytest.mark.parametrize("damping", [0.5, 2.0, 40.0])
def test_damped_dynamics_are_the_exact_discretisation(damping):
    """Transition and process covariance of the damped velocity equal Van Loan's matrix
    exponential of the continuous model (d angle = v dt, dv = -damping v dt + dW)."""
    q, dt = 7.0, 0.05
    dyn = Dynamics(accel_density=q, velocity_damping=damping)
    a = np.array([[0.0, 1.0], [0.0, -damping]])
    g = np.array([[0.0], [1.0]])
    van_loan = expm(np.block([[-a, q * g @ g.T], [np.zeros((2, 2)), a.T]]) * dt)
    phi = van_loan[2:, 2:].T
    cov = phi @ van_loan[:2, 2:]
    f, got = dyn.transition(dt), dyn.process_cov(dt)
    np.testing.assert_allclose(f[np.ix_([0, 4], [0, 4])], phi, rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(got[np.ix_([0, 4], [0, 4])], cov, rtol=1e-7, atol=1e-15)
    np.testing.assert_allclose(f[1:4, 5:8], phi[0, 1] * np.eye(3))


def test_tiny_damping_is_the_random_walk():
    """For tiny damping the random walk's formulas stand in, continuously across the switch."""
    dt = 1 / 30
    walk = Dynamics(velocity_damping=0.0)
    for lam in (1e-9, 2.9e-3, 3.1e-3):
        damped = Dynamics(velocity_damping=lam)
        np.testing.assert_allclose(damped.process_cov(dt), walk.process_cov(dt), rtol=2 * lam * dt)
        np.testing.assert_allclose(damped.transition(dt), walk.transition(dt), rtol=2 * lam * dt)
