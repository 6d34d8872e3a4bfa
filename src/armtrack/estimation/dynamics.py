"""Arm dynamics: the paper's random walk in joint velocities, optionally damped.

The state is ``[angles (4), angular velocities (4), edge biases (2)]``. An edge bias is how many
pixels the foreground mask's edges of a limb (upper arm; forearm with hand) lie outside the
model's: thresholding a blurred edge, a sleeve thicker than measured, a limb that is no exact
cone. It drifts slowly. Over an interval ``dt`` the angles move with the velocities and the
velocities take a random step. With damping ``lam`` the velocity is an Ornstein-Uhlenbeck
process (``dv = -lam v dt + dW``) and the angle its integral; ``lam = 0`` is the paper's
white-noise acceleration. Both the transition and the process covariance are the exact
discretisation for a continuous white acceleration of spectral density ``q`` (rad^2 / s^3), so
they are right for any frame interval, including dropped frames.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

N_ANGLES = 4
ANGLES = slice(0, N_ANGLES)
VELOCITIES = slice(N_ANGLES, 2 * N_ANGLES)
BIAS_UPPER = 2 * N_ANGLES
BIAS_FORE = 2 * N_ANGLES + 1
BIASES = slice(BIAS_UPPER, BIAS_FORE + 1)
N_STATE = 2 * N_ANGLES + 2


@dataclass(frozen=True)
class Dynamics:
    """Random walk in angular velocity, optionally damped.

    Attributes
    ----------
    accel_density : float
        Spectral density of the angular acceleration, rad^2/s^3. Natural arm movements reach
        angular accelerations of tens of rad/s^2 within a tenth of a second.
    velocity_damping : float
        Rate, per second, at which the velocity decays toward zero (0 = the paper's pure random
        walk). Arm movements start and end at rest, so a velocity the image stops supporting
        should not carry the estimate on: without damping, a drift the measurements cannot see
        (the forearm's tilt in depth while the hand tip is hidden) is extrapolated frame after
        frame. The velocity's stationary standard deviation is ``sqrt(q / (2 lam))``: 3.5 rad/s
        with damping 2/s and the default density. Off by default: damping of 2/s tracked as
        many frames as the random walk at 1/3 and natural speed, but about 7 points fewer at
        1.5 and 2 times natural speed, and recovered from losses more slowly.
    """

    accel_density: float = 50.0
    velocity_damping: float = 0.0
    #: Random-walk density of the edge bias, px^2/s.
    bias_density: float = 0.0

    def _gains(self, dt: float) -> tuple[float, float, float, float, float]:
        """The exact discretisation's scalars over ``dt``: the velocity's decay, the angle's gain
        from the velocity, and the process covariance's angle, cross and velocity terms per unit
        density."""
        lam = self.velocity_damping
        x = lam * dt
        # the closed forms cancel as 1 / x^2 (q_aa keeps about 7 digits at x = 1e-4); below that,
        # the random walk's formulas, which differ from them by a relative x at most
        if x < 1e-4:
            return 1.0, dt, dt**3 / 3.0, dt**2 / 2.0, dt
        e1 = -math.expm1(-x)  # 1 - exp(-lam dt)
        e2 = -math.expm1(-2.0 * x)  # 1 - exp(-2 lam dt)
        gain = e1 / lam
        q_aa = (dt - 2.0 * e1 / lam + e2 / (2.0 * lam)) / lam**2
        q_av = (e1 - e2 / 2.0) / lam**2
        q_vv = e2 / (2.0 * lam)
        return 1.0 - e1, gain, q_aa, q_av, q_vv

    def transition(self, dt: float) -> FloatArray:
        """(10, 10) state transition over ``dt`` seconds (read-only: shared between calls)."""
        return _transition(self, dt)

    def process_cov(self, dt: float) -> FloatArray:
        """(10, 10) process noise covariance over ``dt`` seconds (read-only: shared between calls)."""
        return _process_cov(self, dt)


# a file's or a steady camera's frame interval repeats, so each is worked out once; a live
# camera's timestamps may jitter, and then each new interval is worked out anew (the cache keeps
# the last 64)
@lru_cache(maxsize=64)
def _transition(dynamics: Dynamics, dt: float) -> FloatArray:
    decay, gain, _, _, _ = dynamics._gains(dt)
    f = np.eye(N_STATE)
    f[ANGLES, VELOCITIES] = np.eye(N_ANGLES) * gain
    f[VELOCITIES, VELOCITIES] *= decay
    f.flags.writeable = False
    return f


@lru_cache(maxsize=64)
def _process_cov(dynamics: Dynamics, dt: float) -> FloatArray:
    _, _, q_aa, q_av, q_vv = dynamics._gains(dt)
    block = dynamics.accel_density * np.array([[q_aa, q_av], [q_av, q_vv]])
    cov = np.zeros((N_STATE, N_STATE))
    cov[: 2 * N_ANGLES, : 2 * N_ANGLES] = np.kron(block, np.eye(N_ANGLES))
    cov[BIASES, BIASES] = np.eye(2) * dynamics.bias_density * dt
    cov.flags.writeable = False
    return cov
