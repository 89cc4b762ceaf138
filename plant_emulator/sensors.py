"""Sensor models: physical value + seeded noise, quantized to the raw bus steps.

Raw integers (docs/architecture.md): raw = clamp(floor(value/step + 1/2)) to the raw
type's range (ties towards +inf, as the firmware rounds), and the physical reading is
exactly raw * step.

- angle encoder: phi_A + noise                                 step 0.001 deg, 20-bit signed
- strain gauge:  strain_per_moment * sum_i sigma_i v_i + noise  step 0.01 microstrain, int24
- tip gyro:      dphi_A + sum_i psi_i dv_i + bias + noise       step 0.001 deg/s, int16;
                 bias random at start (N(0, gyro_bias)), then a random walk
                 (gyro_drift per sqrt(s) of time between samples)
- ladder length: L + noise                                     step 1 mm, uint16
- cage load cell: payload + noise                              step 0.1 kg, uint16
The strain gauge reads zero in the tared state the plant starts from.
"""
from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from types import MappingProxyType
from typing import TYPE_CHECKING, NamedTuple

from plant_emulator.params import PlantParams

if TYPE_CHECKING:
    from plant_emulator.plant import Plant

#: Raw integer ranges of the bus signals (docs/architecture.md), inclusive.
RAW_RANGES: Mapping[str, tuple[int, int]] = MappingProxyType({
    "lever": (-2**15, 2**15 - 1),
    "angle": (-2**19, 2**19 - 1),
    "strain": (-2**23, 2**23 - 1),
    "gyro": (-2**15, 2**15 - 1),
    "length": (0, 2**16 - 1),
    "load": (0, 2**16 - 1),
})
#: samples' worth of normals drawn at once
_NOISE_BLOCK = 1024
#: the standard normals one sample draws, in ``next_normals()`` order: one per channel and
#: the gyro bias's random walk
_NORMAL_STREAMS = ("angle", "strain", "gyro", "gyro_walk", "length", "load")


def quantize(value: float, step: float, low: int, high: int) -> int:
    """``value / step`` rounded half up, saturated to ``low..high``."""
    raw = math.floor(value / step + 0.5)
    return low if raw < low else high if raw > high else raw


def to_raw(value: float, step: float, signal: str) -> int:
    """Quantize ``value`` to the raw integer of ``signal`` (round half up, then saturate)."""
    return quantize(value, step, *RAW_RANGES[signal])


class SensorReadings(NamedTuple):
    """One sample of every plant sensor at ``t_us``, already quantized.

    Physical values: angle_rad (rad), strain_microstrain, gyro_rad_s (rad/s), length_m (m),
    payload_kg (kg). ``raw`` holds the bus integers under the keys of RAW_RANGES
    (angle in 0.001 deg, strain in 0.01 microstrain, gyro in 0.001 deg/s, length in mm,
    load in 0.1 kg).
    """

    t_us: int
    angle_rad: float
    strain_microstrain: float
    gyro_rad_s: float
    length_m: float
    payload_kg: float
    raw: Mapping[str, int]


class SensorState:
    """Noise streams and gyro bias of one plant's sensors, seeded by ``seed``.

    Noise is drawn in blocks from numpy's Generator(PCG64(seed)); the same seed and the
    same sampling times give the same readings to the bit.
    """

    def __init__(self, params: PlantParams, seed: int) -> None:
        import numpy as np  # here, not at import: the lever profiles use this module's quantizer without numpy

        self.params = params
        self._generator = np.random.default_rng(seed)
        self._block: list[list[float]] = []
        self._row = 0
        self.gyro_bias_rad_s = math.radians(params.noise.gyro_bias_deg_s) * float(self._generator.standard_normal())
        self._last_sample_us: int | None = None
        self._drift_density = math.radians(params.noise.gyro_drift_deg_s_per_sqrt_s)  # rad/s per sqrt(s)
        noise, sensors = params.noise, params.sensors
        #: per channel of CHANNELS: how it reads (:class:`_Channel`)
        self.channels: Mapping[str, _Channel] = {
            "angle": _Channel(_angle_deg, 0, noise.angle_deg, sensors.angle_step_deg, *RAW_RANGES["angle"]),
            "strain": _Channel(_strain_microstrain, 1, noise.strain_microstrain, sensors.strain_step_microstrain,
                               *RAW_RANGES["strain"]),
            "gyro": _Channel(_gyro_deg_s, 2, noise.gyro_deg_s, sensors.gyro_step_deg_s, *RAW_RANGES["gyro"]),
            "length": _Channel(_length_m, 4, noise.length_m, sensors.length_step_m, *RAW_RANGES["length"]),
            "load": _Channel(_load_kg, 5, noise.load_kg, sensors.load_step_kg, *RAW_RANGES["load"]),
        }
        #: the raw steps of CHANNELS (deg, microstrain, deg/s, m, kg): :func:`sample`'s physical readings
        self.steps = (sensors.angle_step_deg, sensors.strain_step_microstrain, sensors.gyro_step_deg_s,
                      sensors.length_step_m, sensors.load_step_kg)
        self._plans: dict[tuple[str, ...], tuple[_Channel, ...]] = {}
        #: perturbations and faults of the raw readings (plant_emulator.sensor_faults; None: none)
        self.perturb: Callable[[int, tuple[str, ...], list[int]], list[int]] | None = None

    def plan(self, channels: tuple[str, ...]) -> tuple[_Channel, ...]:
        """The :class:`_Channel` of each of ``channels`` (names of CHANNELS), cached; KeyError if unknown."""
        plan = self._plans.get(channels)
        if plan is None:
            plan = self._plans[channels] = tuple(self.channels[name] for name in channels)
        return plan

    def next_normals(self) -> list[float]:
        """One standard normal per channel (angle, strain, gyro, gyro_walk, length, load)."""
        if self._row == len(self._block):
            # Python floats: arithmetic on numpy scalars would cost more than the draw
            self._block = self._generator.standard_normal((_NOISE_BLOCK, len(_NORMAL_STREAMS))).tolist()
            self._row = 0
        self._row += 1
        return self._block[self._row - 1]

    def drift(self, t_us: int, normal: float) -> float:
        """Advance the gyro bias random walk to ``t_us``; return the bias (rad/s)."""
        if self._last_sample_us is not None:
            elapsed_s = (t_us - self._last_sample_us) * 1e-6
            self.gyro_bias_rad_s += self._drift_density * math.sqrt(elapsed_s) * normal
        self._last_sample_us = t_us
        return self.gyro_bias_rad_s


#: the channels ``sample_raw`` reads, in the order ``sample`` draws their noise
CHANNELS: tuple[str, ...] = ("angle", "strain", "gyro", "length", "load")


class _Channel(NamedTuple):
    """One channel: ``truth(plant, gyro bias)`` in the channel's unit (deg, microstrain,
    deg/s, m, kg), the index of its normal in ``next_normals()``, the noise standard
    deviation and the raw step in that unit, and the raw range."""

    truth: Callable[[Plant, float], float]
    normal: int
    noise: float
    step: float
    low: int
    high: int


def _angle_deg(plant: Plant, bias: float) -> float:
    return math.degrees(plant.phi)


def _strain_microstrain(plant: Plant, bias: float) -> float:
    return plant.params.sensors.strain_per_moment_microstrain_per_Nm * plant.base_moment_Nm


def _gyro_deg_s(plant: Plant, bias: float) -> float:
    return math.degrees(plant.tip_pitch_rate_rad_s + bias)


def _length_m(plant: Plant, bias: float) -> float:
    return plant.length_m


def _load_kg(plant: Plant, bias: float) -> float:
    return plant.payload_kg


def sample_raw(plant: Plant, channels: tuple[str, ...]) -> list[int]:
    """Raw integers of ``channels`` (names of CHANNELS) at the plant's current time.

    The noise streams and the gyro bias advance exactly as in :func:`sample` (one draw
    for every channel, used or not), so each value equals ``sample(plant).raw[channel]``
    to the bit for the same seed and sampling times; only the channels asked for are
    computed. Unknown channel names raise KeyError.
    """
    state = plant.sensor_state
    normals = state.next_normals()
    bias = state.drift(plant.t_us, normals[3])
    values = [quantize(truth(plant, bias) + noise * normals[normal], step, low, high)
              for truth, normal, noise, step, low, high in state.plan(channels)]
    return values if state.perturb is None else state.perturb(plant.t_us, channels, values)


#: a SensorReadings from a tuple in field order
_new_readings = tuple.__new__


def sample(plant: Plant) -> SensorReadings:
    """Sample all sensors of ``plant`` at its current time (advances its noise streams)."""
    # CHANNELS in order, unpacked and keyed without dict(zip()) and lookups, the tuple made without the
    # NamedTuple's Python __new__: the loops sample 100 times a simulated second
    angle_step, strain_step, gyro_step, length_step, load_step = plant.sensor_state.steps
    angle, strain, gyro, length, load = sample_raw(plant, CHANNELS)
    return _new_readings(SensorReadings, (
        plant.t_us, math.radians(angle * angle_step), strain * strain_step, math.radians(gyro * gyro_step),
        length * length_step, load * load_step,
        {"angle": angle, "strain": strain, "gyro": gyro, "length": length, "load": load}))

