"""Vehicle state estimator: an extended Kalman filter over v_x, v_y, yaw rate r, gyro bias b_g,
the lateral accelerometer's scale error k and the road's grip μ (``States``).

Modules: ``states`` (the named indices of x and P, ``row`` by state name, the prior P0), ``config``
(EstimatorConfig from the parameter table), ``tyre`` (the lateral tyre model, ``peak_slip_angle``),
``process`` (the one process model f(x, u), its Jacobian and the process noise Q), ``observations``
(the observation table: each measurement's sample kind, h(x), H and R), ``backends`` (the
covariance prediction and Joseph-form update: ``filterpy``'s ExtendedKalmanFilter, the ``fast``
preallocated path or the ``compiled`` one, parameter ``estimator.backend``), ``kernels`` (the
numba kernels of ``compiled``, imported only for it), ``filter`` (the Estimator, its one entry
point ``predict_and_observe(t, kind, z)`` and its dispatch table ``SAMPLES``).
"""

from skid_monitor.core.estimator.config import BACKENDS, EstimatorConfig
from skid_monitor.core.estimator.filter import (
    ACCEPTED,
    K_MAX,
    REJECT_NONFINITE,
    REJECT_OUTLIER,
    REJECT_TOO_OLD,
    SAMPLES,
    Estimator,
    Intake,
    StateEstimate,
)
from skid_monitor.core.estimator.observations import OBSERVATIONS, Observation, ObservationKind
from skid_monitor.core.estimator.states import N_STATES, States, row
from skid_monitor.core.estimator.tyre import peak_slip_angle

__all__ = [
    "ACCEPTED", "BACKENDS", "K_MAX", "N_STATES", "OBSERVATIONS", "REJECT_NONFINITE", "REJECT_OUTLIER",
    "REJECT_TOO_OLD", "SAMPLES", "Estimator", "EstimatorConfig", "Intake", "Observation", "ObservationKind",
    "StateEstimate", "States", "peak_slip_angle", "row",
]
