"""``skid_monitor.model``: the public Python API of the skid model (eq. (23), V_Xstab, VehicleParams).

The model lives in :mod:`skid_monitor.core.model`; this module keeps the name users import
(docs/INTERFACE.md, "Python API").
"""

from skid_monitor.core.model import *  # noqa: F403
from skid_monitor.core.model import __all__  # noqa: F401
