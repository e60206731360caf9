"""The filter state: one named index per entry of x (and row/column of P), and rows over them
written by state name.

As openpilot's car_kf names the slices of its state vector, every state here has one name, and
everything laid out over the states — a measurement's row H, the diagonals of the process noise Q
and of the prior P0 — is written with ``row(v_x=…, yaw_rate=…)`` by those names, never by
position.
"""

from __future__ import annotations

__all__ = ["BIAS0", "N_STATES", "P0", "SCALE0", "STATE_NAMES", "STATE_UNITS", "Row", "States", "row"]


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
STATE_NAMES = ("v_x", "v_y", "yaw_rate", "gyro_bias", "accel_scale", "friction")  # row()'s keywords, by index
STATE_UNITS = ("m/s", "m/s", "rad/s", "rad/s", "1", "1")

Row = tuple[float, float, float, float, float, float]  # one value per state, indexed by States


def row(*, v_x: float = 0.0, v_y: float = 0.0, yaw_rate: float = 0.0, gyro_bias: float = 0.0,
        accel_scale: float = 0.0, friction: float = 0.0) -> Row:
    """One value per state (a row H, a diagonal of Q or P0), written by state name; unnamed states 0."""
    return v_x, v_y, yaw_rate, gyro_bias, accel_scale, friction


BIAS0 = 0.01  # rad/s, prior σ of the gyro bias
SCALE0 = 0.1  # prior σ of the lateral accelerometer's scale error k
# The prior covariance's diagonal (unit² of each state): v_x is set by the first wheel sample, r by
# the first gyro sample; μ's variance is set by set_phi when μ is estimated.
P0 = row(v_x=100.0, v_y=4.0, yaw_rate=1.0, gyro_bias=BIAS0**2, accel_scale=SCALE0**2, friction=0.0)
