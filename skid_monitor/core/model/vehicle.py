"""Vehicle parameters of eq. (23), SI units, validated on construction by the parameter table
(:mod:`skid_monitor.core.params`: each field by its spec, a < wheelbase by ``check_axles``)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any

from skid_monitor.core.params import SPECS, check_axles

# dataclass field -> flat parameter name of skid_monitor.core.params
PARAM_NAMES: dict[str, str] = {
    "mass": "vehicle.mass",
    "a": "vehicle.a",
    "wheelbase": "vehicle.wheelbase",
    "cg_height": "vehicle.cg_height",
    "wheel_radius": "vehicle.wheel_radius",
    "yaw_radius_of_gyration": "vehicle.yaw_radius_of_gyration",
    "kF": "vehicle.kF",
    "c_y": "vehicle.c_y",
    "frontal_area": "vehicle.frontal_area",
    "air_density": "air_density",
    "gravity": "gravity",
}


def _default(field: str) -> float:
    """The default of the parameter behind a field, from the parameter table."""
    value = SPECS[PARAM_NAMES[field]].default
    assert isinstance(value, float), field
    return value


@dataclass(frozen=True, slots=True)
class VehicleParams:
    """The vehicle of eq. (23). Defaults: the paper's vehicle (MODEL.md), no side wind. Ranges: the
    parameter table's (a value the node refuses is refused here, with the same message).

    mass                    m_a, kg
    a                       front axle to centre of mass, m (< wheelbase)
    wheelbase               L, m
    cg_height               h, centre-of-mass height, m (h = r_d is legal)
    wheel_radius            r_d, dynamic rolling radius, m
    yaw_radius_of_gyration  i_z = sqrt(I_zc / m_a), m
    kF                      aerodynamic drag factor k·F, N·s²/m²
    c_y                     lateral aerodynamic coefficient c_Y (either sign; 0 = no side wind)
    frontal_area            F, projected area for the lateral air force, m²
    air_density             ρ, kg/m³
    gravity                 g, m/s²
    """

    # the defaults are the parameter table's (PARAMS, their one home)
    mass: float = _default("mass")
    a: float = _default("a")
    wheelbase: float = _default("wheelbase")
    cg_height: float = _default("cg_height")
    wheel_radius: float = _default("wheel_radius")
    yaw_radius_of_gyration: float = _default("yaw_radius_of_gyration")
    kF: float = _default("kF")
    c_y: float = _default("c_y")
    frontal_area: float = _default("frontal_area")
    air_density: float = _default("air_density")
    gravity: float = _default("gravity")

    def __post_init__(self) -> None:
        for f in fields(self):
            value = SPECS[PARAM_NAMES[f.name]].check(getattr(self, f.name))
            object.__setattr__(self, f.name, value)
        check_axles(self.a, self.wheelbase)

    @classmethod
    def paper(cls) -> VehicleParams:
        """The paper's vehicle (MODEL.md), c_Y = 0."""
        return cls()

    @classmethod
    def from_params(cls, values: Mapping[str, Any]) -> VehicleParams:
        """From the flat parameter dict of skid_monitor.core.params; missing keys keep the paper's value."""
        kwargs = {f: values[name] for f, name in PARAM_NAMES.items() if name in values}
        return cls(**kwargs)

    @property
    def b(self) -> float:
        """Centre of mass to rear axle, m."""
        return self.wheelbase - self.a
