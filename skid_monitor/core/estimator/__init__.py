"""Vehicle state estimator: an extended Kalman filter over v_x, v_y, yaw rate r, gyro bias b_g,
the lateral accelerometer's scale error k and the road's grip μ (``States``).

Modules: ``states`` (the named indices of x and P), ``config`` (EstimatorConfig from the parameter
table), ``tyre`` (the lateral tyre model, ``peak_slip_angle``), ``process`` (the one process model
f(x, u) and its Jacobian), ``observations`` (each measurement's h(x), H and R), ``backends`` (the
covariance prediction and Joseph-form update: ``filterpy``'s ExtendedKalmanFilter or the ``fast``
preallocated path, parameter ``estimator.backend``), ``filter`` (the Estimator and its one entry
point ``predict_and_observe(t, kind, z)``).
"""

from skid_monitor.core.estimator.config import BACKENDS, EstimatorConfig
from skid_monitor.core.estimator.filter import (
    ACCEPTED,
    K_MAX,
    REJECT_NONFINITE,
    REJECT_OUTLIER,
    REJECT_TOO_OLD,
    Estimator,
    StateEstimate,
)
from skid_monitor.core.estimator.observations import OBSERVATIONS, Observation, ObservationKind
from skid_monitor.core.estimator.states import N_STATES, States
from skid_monitor.core.estimator.tyre import peak_slip_angle

__all__ = [
    "ACCEPTED", "BACKENDS", "K_MAX", "N_STATES", "OBSERVATIONS", "REJECT_NONFINITE", "REJECT_OUTLIER",
    "REJECT_TOO_OLD", "Estimator", "EstimatorConfig", "Observation", "ObservationKind", "StateEstimate", "States",
    "peak_slip_angle",
]
