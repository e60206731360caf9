"""Vehicle parameters of eq. (23), SI units, validated on construction."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any

from skid_monitor.errors import ParameterError

# dataclass field -> flat parameter name of skid_monitor/params.py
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


@dataclass(frozen=True, slots=True)
class VehicleParams:
    """The vehicle of eq. (23). Defaults: the paper's vehicle (MODEL.md), no side wind.

    mass                    m_a, kg (> 0)
    a                       front axle to centre of mass, m (0 < a < wheelbase)
    wheelbase               L, m (> 0)
    cg_height               h, centre-of-mass height, m (≥ 0; h = r_d is legal)
    wheel_radius            r_d, dynamic rolling radius, m (> 0)
    yaw_radius_of_gyration  i_z = sqrt(I_zc / m_a), m (> 0)
    kF                      aerodynamic drag factor k·F, N·s²/m² (≥ 0)
    c_y                     lateral aerodynamic coefficient c_Y (any sign; 0 = no side wind)
    frontal_area            F, projected area for the lateral air force, m² (≥ 0)
    air_density             ρ, kg/m³ (≥ 0)
    gravity                 g, m/s² (> 0)
    """

    mass: float = 1500.0
    a: float = 1.2
    wheelbase: float = 2.5
    cg_height: float = 0.5
    wheel_radius: float = 0.29
    yaw_radius_of_gyration: float = 1.3
    kF: float = 0.58
    c_y: float = 0.0
    frontal_area: float = 2.2
    air_density: float = 1.22
    gravity: float = 9.81

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ParameterError(f"{PARAM_NAMES[f.name]}: expected a number, got {value!r}")
            if not math.isfinite(value):
                raise ParameterError(f"{PARAM_NAMES[f.name]}: must be finite, got {value!r}")
            object.__setattr__(self, f.name, float(value))
        positive = ("mass", "a", "wheelbase", "wheel_radius", "yaw_radius_of_gyration", "gravity")
        for name in positive:
            if getattr(self, name) <= 0.0:
                raise ParameterError(f"{PARAM_NAMES[name]}: must be > 0, got {getattr(self, name):g}")
        for name in ("cg_height", "kF", "frontal_area", "air_density"):
            if getattr(self, name) < 0.0:
                raise ParameterError(f"{PARAM_NAMES[name]}: must be ≥ 0, got {getattr(self, name):g}")
        if self.a >= self.wheelbase:
            raise ParameterError(
                f"vehicle.a must be < vehicle.wheelbase ({self.wheelbase:g} m), got {self.a:g} m")

    @classmethod
    def paper(cls) -> VehicleParams:
        """The paper's vehicle (MODEL.md), c_Y = 0."""
        return cls()

    @classmethod
    def from_params(cls, values: Mapping[str, Any]) -> VehicleParams:
        """From the flat parameter dict of skid_monitor/params.py; missing keys keep the paper's value."""
        kwargs = {f: values[name] for f, name in PARAM_NAMES.items() if name in values}
        return cls(**kwargs)

    @property
    def b(self) -> float:
        """Centre of mass to rear axle, m."""
        return self.wheelbase - self.a
