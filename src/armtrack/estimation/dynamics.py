"""Arm dynamics: the paper's random walk in joint velocities (white-noise acceleration).

The state is ``[angles (4), angular velocities (4), edge biases (2)]``. An edge bias is how many
pixels the foreground mask's edges of a limb (upper arm; forearm with hand) lie outside the
model's: thresholding a blurred edge, a sleeve thicker than measured, a limb that is no exact
cone. It drifts slowly. Over an interval ``dt`` the angles move
by ``velocity * dt`` and the velocities take a random step; the process covariance is the
exact discretisation of a continuous white acceleration of spectral density ``q``
(rad^2 / s^3), so it is right for any frame interval, including dropped frames.
"""

from __future__ import annotations

from dataclasses import dataclass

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
    """Random walk in angular velocity.

    Attributes
    ----------
    accel_density : float
        Spectral density of the angular acceleration, rad^2/s^3. Natural arm movements reach
        angular accelerations of tens of rad/s^2 within a tenth of a second.
    velocity_damping : float
        Per-second decay of the velocity toward zero (0 = the paper's pure random walk). It damps
        the mean only; the process covariance stays the undamped random walk's (a slight
        over-estimate when damping is on).
    """

    accel_density: float = 50.0
    velocity_damping: float = 0.0
    #: Random-walk density of the edge bias, px^2/s.
    bias_density: float = 0.0

    def transition(self, dt: float) -> FloatArray:
        """(10, 10) state transition over ``dt`` seconds."""
        f = np.eye(N_STATE)
        decay = float(np.exp(-self.velocity_damping * dt))
        f[ANGLES, VELOCITIES] = np.eye(N_ANGLES) * dt
        f[VELOCITIES, VELOCITIES] *= decay
        return f

    def process_cov(self, dt: float) -> FloatArray:
        """(10, 10) process noise covariance over ``dt`` seconds."""
        q = self.accel_density
        block = q * np.array([[dt**3 / 3.0, dt**2 / 2.0], [dt**2 / 2.0, dt]])
        cov = np.zeros((N_STATE, N_STATE))
        cov[: 2 * N_ANGLES, : 2 * N_ANGLES] = np.kron(block, np.eye(N_ANGLES))
        cov[BIASES, BIASES] = np.eye(2) * self.bias_density * dt
        return cov
