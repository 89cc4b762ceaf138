"""Sensor perturbations and faults: what a miscalibrated or failing sensor reads instead.

Applied to the raw integers of every sample: ``plant_emulator.sensors.sample_raw`` hands them to the
plant's ``SensorState.perturb`` (None: untouched, the readings bit-identical to an unperturbed plant).
Per channel first a calibration error, ``raw * scale + bias / step`` rounded half up (the noise is
scaled with the signal, as a gain error of the sensor's electronics would), then the faults in the
order given, each from ``start_s`` on:

- ``stuck``: the channel repeats the raw value of its last sample before ``start_s``;
- ``drift``: a bias rising at ``value`` (the channel's unit per s): ``value * (t - start_s)``;
- ``bias_step``: ``value`` (the channel's unit) added;
- ``noise_burst``: extra white noise of standard deviation ``value`` (the channel's unit) until
  ``end_s``, drawn from its own stream (numpy PCG64 seeded by (seed, channel index, fault index)), so
  that a fault never moves the other noise streams.

Every fault ends at ``end_s`` (default: never). The result is saturated to the channel's raw range.
The channels' units: angle deg, strain microstrain, gyro deg/s, length m, load kg.
"""
from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Literal

from plant_emulator.params import PlantParams
from plant_emulator.sensors import CHANNELS, RAW_RANGES, quantize

FaultKind = Literal["stuck", "drift", "bias_step", "noise_burst"]
FAULT_KINDS: tuple[FaultKind, ...] = ("stuck", "drift", "bias_step", "noise_burst")
#: the raw step of each channel in its unit: the name of its PlantParams.sensors field
_STEP_FIELDS = {"angle": "angle_step_deg", "strain": "strain_step_microstrain", "gyro": "gyro_step_deg_s",
                "length": "length_step_m", "load": "load_step_kg"}


@dataclass(frozen=True)
class SensorFault:
    """One fault of one sensor (a name of ``plant_emulator.sensors.CHANNELS``): ``kind`` (FAULT_KINDS)
    from ``start_s`` until ``end_s`` (s; inf: to the end), ``value`` in the channel's unit (drift: per s;
    noise_burst: the standard deviation; stuck: unused)."""

    sensor: str
    kind: FaultKind
    start_s: float
    end_s: float = math.inf
    value: float = 0.0

    def __post_init__(self) -> None:
        if self.sensor not in CHANNELS:
            raise ValueError(f"sensor fault: sensor {self.sensor!r} is unknown; use one of {', '.join(CHANNELS)}")
        if self.kind not in FAULT_KINDS:
            raise ValueError(f"sensor fault: kind {self.kind!r} is unknown; use one of {', '.join(FAULT_KINDS)}")
        if not (0.0 <= self.start_s < self.end_s):
            raise ValueError(f"sensor fault: start_s = {self.start_s!r} must be >= 0 and before end_s = {self.end_s!r}")


class Perturbation:
    """The ``SensorState.perturb`` hook: ``perturb(t_us, channels, raw values) -> raw values``.

    ``scale`` and ``bias`` map a channel to its gain (1: none) and offset (its unit); ``faults`` apply
    in order after them; ``seed`` seeds the noise bursts' streams."""

    def __init__(self, params: PlantParams, scale: Mapping[str, float], bias: Mapping[str, float],
                 faults: Sequence[SensorFault], seed: int) -> None:
        import numpy as np

        self._step = {name: getattr(params.sensors, field) for name, field in _STEP_FIELDS.items()}
        self._scale, self._bias = dict(scale), dict(bias)
        self._faults = tuple(faults)
        self._held: dict[int, int] = {}  # fault index -> the stuck value
        self._streams = {index: np.random.default_rng([seed, CHANNELS.index(fault.sensor), index])
                         for index, fault in enumerate(self._faults) if fault.kind == "noise_burst"}

    def __call__(self, t_us: int, channels: Sequence[str], values: list[int]) -> list[int]:
        t_s = t_us * 1e-6
        out = []
        for name, raw in zip(channels, values):
            step = self._step[name]
            scale, bias = self._scale.get(name, 1.0), self._bias.get(name, 0.0)
            value = raw * scale + bias / step if (scale != 1.0 or bias != 0.0) else float(raw)
            for index, fault in enumerate(self._faults):
                if fault.sensor != name:
                    continue
                if not fault.start_s <= t_s < fault.end_s:
                    if fault.kind == "stuck" and t_s < fault.start_s:
                        self._held[index] = math.floor(value + 0.5)
                    continue
                if fault.kind == "stuck":
                    value = float(self._held.get(index, math.floor(value + 0.5)))
                elif fault.kind == "drift":
                    value += fault.value * (t_s - fault.start_s) / step
                elif fault.kind == "bias_step":
                    value += fault.value / step
                else:
                    value += fault.value * float(self._streams[index].standard_normal()) / step
            out.append(quantize(value, 1.0, *RAW_RANGES[name]))
        return out


def perturbation(params: PlantParams, scale: Mapping[str, float], bias: Mapping[str, float],
                 faults: Sequence[SensorFault], seed: int) -> Perturbation | None:
    """The hook for these perturbations, or None when none changes a reading (scales 1, biases 0,
    no faults): then the readings stay those of the unperturbed plant, bit for bit."""
    if all(value == 1.0 for value in scale.values()) and all(value == 0.0 for value in bias.values()) and not faults:
        return None
    return Perturbation(params, scale, bias, faults, seed)
