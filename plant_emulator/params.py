"""Plant parameters: frozen dataclasses loaded from a schema-checked TOML file.

The default file is ``plant_emulator/params/dlk55cs.toml``; every value there is marked
``paper``, ``derived`` (our modelling, not measured), ``measured`` (by hand on the real
machine) or ``identified`` (estimated from recorded CAN traces by ``ladder identify``) in its
``[provenance]`` tables, and ``PlantParams.provenance`` keeps those marks. A file with a value
marked ``identified`` names the recordings it comes from in ``[sources] recordings`` (each
"FILE sha256:HEX"), kept in ``PlantParams.sources``.
"""
from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType
from typing import Any

from plant_emulator.config import ConfigError, Field, load_toml, validate

DEFAULT_PARAMS_PATH = Path(__file__).with_name("params") / "dlk55cs.toml"
#: the provenance marks, in the order of trust in the source: a value "identified" names its
#: recordings in [sources] recordings
PROVENANCE_KINDS = ("paper", "derived", "measured", "identified")
MAX_MODES = 3


@dataclass(frozen=True)
class BeamParams:
    """Stepped telescopic beam (sections extend together; EI and mass summed where they overlap)."""

    section_count: int
    section_length_m: float
    ladder_mass_kg: float
    section_mass_ratio: float
    ei_base_Nm2: float
    section_ei_ratio: float
    base_spring_Nm_per_rad: float
    cage_mass_kg: float
    payload_max_kg: float
    length_min_m: float
    length_max_m: float
    stiffness_scale: float
    mode_count: int

    def section_masses_kg(self) -> tuple[float, ...]:
        """Section masses, base section first (geometric series summing to ladder_mass_kg)."""
        ratio, count = self.section_mass_ratio, self.section_count
        first = self.ladder_mass_kg / count if ratio == 1.0 else self.ladder_mass_kg * (1 - ratio) / (1 - ratio**count)
        return tuple(first * ratio**k for k in range(count))

    def section_ei_Nm2(self) -> tuple[float, ...]:
        """Bending stiffness of each section (N m^2), stiffness_scale applied, base first."""
        return tuple(self.stiffness_scale * self.ei_base_Nm2 * self.section_ei_ratio**k for k in range(self.section_count))


@dataclass(frozen=True)
class DampingParams:
    """Modal damping ratios D_i (dimensionless), mode 0 first."""

    ratios: tuple[float, ...]


@dataclass(frozen=True)
class ActuatorParams:
    """Hydraulic raising drive: 1st-order lag with an angle-dependent gain k_A(phi)."""

    bandwidth_hz: float
    max_rate_deg_s: float
    end_stop_min_deg: float
    end_stop_max_deg: float
    cylinder_anchor_x_m: float
    cylinder_anchor_y_m: float
    cylinder_rod_eye_m: float
    reference_angle_deg: float
    rate_at_reference_deg_s: float

    @property
    def tau_s(self) -> float:
        """Time constant tau_A = 1/(2 pi bandwidth) (s)."""
        return 1.0 / (2.0 * math.pi * self.bandwidth_hz)

    @property
    def max_rate_rad_s(self) -> float:
        return math.radians(self.max_rate_deg_s)

    def cylinder_lever_arm_m(self, phi_rad: float) -> float:
        """ds/dphi (m/rad): cylinder extension per radian of raising angle at phi."""
        eye, cos_phi, sin_phi = self.cylinder_rod_eye_m, math.cos(phi_rad), math.sin(phi_rad)
        dx = eye * cos_phi - self.cylinder_anchor_x_m
        dy = eye * sin_phi - self.cylinder_anchor_y_m
        return eye * (dy * cos_phi - dx * sin_phi) / math.hypot(dx, dy)

    def gain_rad_s(self, phi_rad: float) -> float:
        """k_A(phi) (rad/s per unit command): constant cylinder speed over the lever arm."""
        reference_rad = math.radians(self.reference_angle_deg)
        cylinder_speed = math.radians(self.rate_at_reference_deg_s) * self.cylinder_lever_arm_m(reference_rad)
        return cylinder_speed / self.cylinder_lever_arm_m(phi_rad)


@dataclass(frozen=True)
class SensorParams:
    """Raw steps (docs/architecture.md) and the strain gauge's sensitivity."""

    angle_step_deg: float
    strain_step_microstrain: float
    gyro_step_deg_s: float
    length_step_m: float
    load_step_kg: float
    strain_per_moment_microstrain_per_Nm: float


@dataclass(frozen=True)
class NoiseParams:
    """Standard deviations of the sensor noises; gyro bias and its random-walk drift."""

    angle_deg: float
    strain_microstrain: float
    gyro_deg_s: float
    gyro_bias_deg_s: float
    gyro_drift_deg_s_per_sqrt_s: float
    length_m: float
    load_kg: float


@dataclass(frozen=True)
class PlantParams:
    """All plant parameters; ``provenance`` maps each dotted key to one of PROVENANCE_KINDS;
    ``sources``: the recordings the ``identified`` values come from (each "FILE sha256:HEX")."""

    beam: BeamParams
    damping: DampingParams
    actuator: ActuatorParams
    sensors: SensorParams
    noise: NoiseParams
    provenance: Mapping[str, str] = dataclasses.field(compare=False, repr=False)
    sources: tuple[str, ...] = dataclasses.field(default=(), compare=False, repr=False)


_POSITIVE: dict[str, Any] = {"min": 0.0, "exclusive_min": True, "required": True}
_NON_NEGATIVE: dict[str, Any] = {"min": 0.0, "required": True}
_RATIO: dict[str, Any] = {"min": 0.0, "max": 1.0, "exclusive_min": True, "required": True}

VALUE_SCHEMA: dict[str, Field] = {
    "beam.section_count": Field(int, min=1, max=12, required=True),
    "beam.section_length_m": Field(float, **_POSITIVE),
    "beam.ladder_mass_kg": Field(float, **_POSITIVE),
    "beam.section_mass_ratio": Field(float, **_RATIO),
    "beam.ei_base_Nm2": Field(float, **_POSITIVE),
    "beam.section_ei_ratio": Field(float, **_RATIO),
    "beam.base_spring_Nm_per_rad": Field(float, **_POSITIVE),
    "beam.cage_mass_kg": Field(float, **_NON_NEGATIVE),
    "beam.payload_max_kg": Field(float, **_NON_NEGATIVE),
    "beam.length_min_m": Field(float, **_POSITIVE),
    "beam.length_max_m": Field(float, **_POSITIVE),
    "beam.stiffness_scale": Field(float, min=0.0, max=10.0, exclusive_min=True, required=True),
    "beam.mode_count": Field(int, min=1, max=MAX_MODES, required=True),
    "damping.ratios": Field(list, min=1, max=MAX_MODES, item=Field(float, **_RATIO), required=True),
    "actuator.bandwidth_hz": Field(float, min=0.0, max=100.0, exclusive_min=True, required=True),
    "actuator.max_rate_deg_s": Field(float, **_POSITIVE),
    "actuator.end_stop_min_deg": Field(float, min=-90.0, max=90.0, required=True),
    "actuator.end_stop_max_deg": Field(float, min=-90.0, max=90.0, required=True),
    "actuator.cylinder_anchor_x_m": Field(float, min=-10.0, max=10.0, required=True),
    "actuator.cylinder_anchor_y_m": Field(float, min=-10.0, max=10.0, required=True),
    "actuator.cylinder_rod_eye_m": Field(float, min=0.0, max=20.0, exclusive_min=True, required=True),
    "actuator.reference_angle_deg": Field(float, min=-90.0, max=90.0, required=True),
    "actuator.rate_at_reference_deg_s": Field(float, **_POSITIVE),
    "sensors.angle_step_deg": Field(float, **_POSITIVE),
    "sensors.strain_step_microstrain": Field(float, **_POSITIVE),
    "sensors.gyro_step_deg_s": Field(float, **_POSITIVE),
    "sensors.length_step_m": Field(float, **_POSITIVE),
    "sensors.load_step_kg": Field(float, **_POSITIVE),
    "sensors.strain_per_moment_microstrain_per_Nm": Field(float, **_POSITIVE),
    "noise.angle_deg": Field(float, **_NON_NEGATIVE),
    "noise.strain_microstrain": Field(float, **_NON_NEGATIVE),
    "noise.gyro_deg_s": Field(float, **_NON_NEGATIVE),
    "noise.gyro_bias_deg_s": Field(float, **_NON_NEGATIVE),
    "noise.gyro_drift_deg_s_per_sqrt_s": Field(float, **_NON_NEGATIVE),
    "noise.length_m": Field(float, **_NON_NEGATIVE),
    "noise.load_kg": Field(float, **_NON_NEGATIVE),
}

#: The recordings the identified values come from (``ladder identify`` writes them).
SOURCES_KEY = "sources.recordings"

#: The file's schema: every value plus its provenance mark, and the sources of identified values.
SCHEMA: dict[str, Field] = {
    **VALUE_SCHEMA,
    **{f"provenance.{key}": Field(str, choices=PROVENANCE_KINDS, required=True) for key in VALUE_SCHEMA},
    SOURCES_KEY: Field(list, item=Field(str), default=[]),
}

_SECTIONS = {"beam": BeamParams, "damping": DampingParams, "actuator": ActuatorParams,
             "sensors": SensorParams, "noise": NoiseParams}


def load_params(path: str | Path | None = None, overrides: Mapping[str, Any] | None = None) -> PlantParams:
    """Load plant parameters from ``path`` (default: dlk55cs.toml), then apply ``overrides``.

    ``overrides`` maps dotted keys to values, e.g. ``{"beam.stiffness_scale": 1.1}``; they
    are checked like the file and keep the file's provenance marks. Raises ConfigError.
    """
    source = str(path if path is not None else DEFAULT_PARAMS_PATH)
    values = load_toml(source, SCHEMA)
    values.update(validate(dict(overrides or {}), VALUE_SCHEMA, "overrides", partial=True))
    _check_consistency(values, source if not overrides else f"{source} with overrides")
    sections = {
        name: cls(**{
            key.partition(".")[2]: tuple(value) if isinstance(value, list) else value
            for key, value in values.items() if key.partition(".")[0] == name
        })
        for name, cls in _SECTIONS.items()
    }
    provenance = {key.partition(".")[2]: mark for key, mark in values.items() if key.startswith("provenance.")}
    return PlantParams(**sections, provenance=MappingProxyType(provenance), sources=tuple(values[SOURCES_KEY]))


def _check_consistency(values: Mapping[str, Any], source: str) -> None:
    """Cross-key rules that a per-key range cannot express."""
    def require(ok: bool, message: str) -> None:
        if not ok:
            raise ConfigError(f"{source}: {message}")

    identified = sorted(key.partition(".")[2] for key, mark in values.items()
                        if key.startswith("provenance.") and mark == "identified")
    require(not identified or values[SOURCES_KEY],
            f"{identified[0] if identified else ''} is marked identified but the file names no recording: "
            f"give [sources] recordings = [\"FILE sha256:HEX\", ...] (as `ladder identify` writes it) "
            "or mark the value measured")
    count, section = values["beam.section_count"], values["beam.section_length_m"]
    require(values["beam.length_min_m"] < values["beam.length_max_m"],
            "beam.length_min_m must be smaller than beam.length_max_m")
    require(section <= values["beam.length_min_m"] and values["beam.length_max_m"] <= count * section,
            f"the length range [beam.length_min_m, beam.length_max_m] must lie within "
            f"[{section:g}, {count * section:g}] m (one section .. all sections end to end)")
    require(len(values["damping.ratios"]) >= values["beam.mode_count"],
            f"damping.ratios has {len(values['damping.ratios'])} values but beam.mode_count is "
            f"{values['beam.mode_count']}: give one damping ratio per mode")
    require(values["actuator.end_stop_min_deg"] < values["actuator.end_stop_max_deg"],
            "actuator.end_stop_min_deg must be smaller than actuator.end_stop_max_deg")
    actuator = ActuatorParams(**{k.partition(".")[2]: v for k, v in values.items() if k.startswith("actuator.")})
    stops = (values["actuator.end_stop_min_deg"], values["actuator.end_stop_max_deg"], values["actuator.reference_angle_deg"])
    require(all(actuator.cylinder_lever_arm_m(math.radians(a)) > 0.0 for a in _angle_grid(*stops)),
            "the cylinder geometry (actuator.cylinder_*) must raise the ladder over the whole angle range "
            "(positive lever arm between the end stops and at the reference angle)")


def _angle_grid(low_deg: float, high_deg: float, reference_deg: float) -> list[float]:
    return [low_deg + (high_deg - low_deg) * k / 64 for k in range(65)] + [reference_deg]


#: the white-noise standard deviations ``noise_factor`` scales (not the gyro's bias and its drift)
NOISE_KEYS = ("noise.angle_deg", "noise.strain_microstrain", "noise.gyro_deg_s", "noise.length_m", "noise.load_kg")


@functools.lru_cache(maxsize=16)
def scaled_params(path: str | Path | None = None, stiffness_factor: float = 1.0, mass_factor: float = 1.0,
                  payload_kg: float = 0.0, damping_factor: float = 1.0, noise_factor: float = 1.0) -> PlantParams:
    """The parameters of ``path`` (None: the default file) for a study of a stiffer or
    heavier ladder: ``stiffness_factor`` multiplies EI and the base spring
    (``beam.stiffness_scale``); ``mass_factor`` the ladder mass and the tip mass (cage
    + ``payload_kg``, the extra mass added to the cage; the load cell still reads the
    nominal payload); ``damping_factor`` every modal damping ratio; ``noise_factor`` the
    sensors' white-noise standard deviations (NOISE_KEYS). The one place the study factors
    are applied; raises ConfigError (e.g. a damping ratio above 1)."""
    nominal = load_params(path)
    beam = nominal.beam
    overrides: dict[str, Any] = {"beam.stiffness_scale": beam.stiffness_scale * stiffness_factor}
    if mass_factor != 1.0:
        overrides["beam.ladder_mass_kg"] = beam.ladder_mass_kg * mass_factor
        overrides["beam.cage_mass_kg"] = beam.cage_mass_kg * mass_factor + payload_kg * (mass_factor - 1.0)
    if damping_factor != 1.0:
        overrides["damping.ratios"] = [ratio * damping_factor for ratio in nominal.damping.ratios]
    if noise_factor != 1.0:
        for key in NOISE_KEYS:
            section, _, name = key.partition(".")
            overrides[key] = getattr(getattr(nominal, section), name) * noise_factor
    return load_params(path, overrides)
