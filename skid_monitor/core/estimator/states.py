"""The filter state: one named index per entry of x (and row/column of P)."""

from __future__ import annotations

__all__ = ["N_STATES", "STATE_UNITS", "States"]


class States:
    """Indices into the state vector x = [v_x, v_y, r, b_g, k, μ] and the covariance P."""

    V_X = 0  # longitudinal velocity at the centre of mass, m/s
    V_Y = 1  # lateral velocity at the centre of mass, m/s
    YAW_RATE = 2  # r, rad/s
    GYRO_BIAS = 3  # b_g: the gyro reads r + b_g, rad/s
    ACCEL_SCALE = 4  # k: the lateral accelerometer reads a_y·(1 + k) (roll leakage), 1
    FRICTION = 5  # μ, the road's grip coefficient (frozen at φ unless estimated), 1
    VELOCITY = slice(V_X, V_Y + 1)  # v_x, v_y
    KINEMATIC = slice(V_X, YAW_RATE + 1)  # v_x, v_y, r: the states the process model moves


N_STATES = 6
STATE_UNITS = ("m/s", "m/s", "rad/s", "rad/s", "1", "1")
