"""The signals identification reads, as one uniformly sampled :class:`Recording`.

A recording holds, per ECU cycle k (t_k = k * ts_s): the valve command u_k (-1..1) that the
valve holds from t_k to t_{k+1}, and the sensor readings (angle encoder in rad, strain gauge
in microstrain, tip gyro in rad/s), each sampled its own delay (s) before u_k takes effect,
at t_k - delay (0 <= delay < ts_s: the emulator's in-memory run samples at t_k, delay 0); the
ladder length (m) and cage load (kg) as medians. From a CAN trace
(:func:`recording_from_trace`) only the DBC signals count: ValveCommand.Valve_Command,
AngleEncoder, StrainGauge, TipGyro, LengthLoad, frames with a good CRC, decoded by
tools.trace; each sensor is taken at the latest frame before each cycle's valve frame (the
ECU latches the latest frames before its cycle), a lost valve frame's cycle on the grid of
the others, and its delay is measured from the time stamps: the median, over the valve
frames, of the valve frame's time stamp less that of the sensor frame taken for its cycle
(the valve acts when its frame arrives; the sensor sampled before its frame arrived, so the
bus time of the sensor frame, about 0.2 ms a frame at 500 kbit/s, is not seen).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from can_io.files import sha256_of
from tools.errors import UserError
from tools.trace.analyse import decode_trace
from tools.trace.signals import Series, seconds_after, trace_signals, trace_span

#: what a trace must hold, by DBC message, for identification
NEEDED_MESSAGES = {
    "ValveCommand": "the ECU's valve command (Valve_Command)",
    "AngleEncoder": "the angle encoder (Encoder_RaiseAngle)",
    "StrainGauge": "the strain gauge (Strain_BaseStrain)",
    "TipGyro": "the tip gyro (Gyro_PitchRate)",
    "LengthLoad": "the ladder length and cage load",
}


#: the rest at the start a recording needs (s): the gyro bias is its mean gyro reading
MIN_REST_S = 1.0
#: the least travel of the angle encoder over a recording (deg): below it the drive did not
#: follow the valve
MIN_ANGLE_TRAVEL_DEG = 0.05
#: the least ratio of the strain's standard deviation after the rest to its noise at rest:
#: below it the sway is too small to identify (the experiment gives 23-140 at 12-53.2 m)
MIN_SWAY_TO_NOISE = 5.0
#: the largest spread (max - min) of the length (m) and load (kg) readings over a recording:
#: one recording is one length and one load (the sensors' noise: 0.002 m, 1 kg)
MAX_LENGTH_SPREAD_M, MAX_LOAD_SPREAD_KG = 0.1, 20.0


class IdentifyError(UserError):
    """A recording that cannot be identified: what is missing and what to record instead."""


@dataclass(frozen=True, eq=False)
class Recording:
    """Uniform samples of one identification experiment (see the module docstring).

    ts_s: sample interval (s); valve: command per cycle (-1..1); angle_rad, strain_microstrain,
    gyro_rad_s: readings at t_k - their delay; length_m, payload_kg: medians; source: where it
    came from (a trace's file name and sha256, "NAME sha256:HEX", or a description of the
    emulator run); sha256: the trace file's SHA-256 (hex; empty for the emulator);
    angle_delay_s, strain_delay_s, gyro_delay_s: each sensor's delay (s) from its sample to
    the valve command taking effect, in [0, ts_s) (ValueError otherwise).
    """

    ts_s: float
    valve: np.ndarray
    angle_rad: np.ndarray
    strain_microstrain: np.ndarray
    gyro_rad_s: np.ndarray
    length_m: float
    payload_kg: float
    source: str
    sha256: str = ""
    angle_delay_s: float = 0.0
    strain_delay_s: float = 0.0
    gyro_delay_s: float = 0.0

    def __post_init__(self) -> None:
        for name in ("angle_delay_s", "strain_delay_s", "gyro_delay_s"):
            delay = getattr(self, name)
            if not 0.0 <= delay < self.ts_s:
                raise ValueError(f"recording {self.source}: {name} = {delay!r} s is not within [0, {self.ts_s:g}) s")

    @property
    def duration_s(self) -> float:
        return len(self.valve) * self.ts_s

    def checked(self, min_duration_s: float = 10.0) -> Recording:
        """This recording if it can be identified, else IdentifyError saying what to record: at
        least ``min_duration_s`` (s) long, the valve moving, MIN_REST_S at rest first, the angle
        moving MIN_ANGLE_TRAVEL_DEG and the strain MIN_SWAY_TO_NOISE times its noise at rest."""
        where = f"recording {self.source}"
        if len(self.valve) < 2 or self.duration_s < min_duration_s:
            raise IdentifyError(f"{where}: {self.duration_s:.1f} s is too short; record at least "
                                f"{min_duration_s:g} s (the valve-step experiment: rest, steps, free decays)")
        if not np.any(np.abs(self.valve) > 0.05):
            raise IdentifyError(f"{where}: the valve command never leaves rest (|u| <= 0.05): no excitation; "
                                "record valve steps or a chirp (the identification experiment)")
        rest = self.rest_samples()
        if rest * self.ts_s < MIN_REST_S:
            raise IdentifyError(f"{where}: the valve is at rest for {rest * self.ts_s:.2f} s at the "
                                f"start; record at least {MIN_REST_S:g} s at rest first (for the gyro bias)")
        travel_deg = math.degrees(float(np.ptp(self.angle_rad)))
        if travel_deg < MIN_ANGLE_TRAVEL_DEG:
            raise IdentifyError(f"{where}: the angle encoder moves by {travel_deg:.3f} deg only over the recording: "
                                "no excitation reached the ladder; record with the drive following the valve "
                                "(hydraulics on, deadman held: the ECU's identification mode)")
        noise = float(np.std(self.strain_microstrain[:rest]))
        sway = float(np.std(self.strain_microstrain[rest:]))
        if sway < MIN_SWAY_TO_NOISE * noise:
            raise IdentifyError(f"{where}: the sway is too small: the strain varies by {sway:.2f} microstrain (std) "
                                f"after the rest, {sway / noise:.1f} times its noise at rest (at least "
                                f"{MIN_SWAY_TO_NOISE:g} needed); record larger valve steps (the identification "
                                "experiment's amplitude)")
        return self

    def rest_samples(self) -> int:
        """How many samples at the start have the valve at rest (u = 0)."""
        moving = np.flatnonzero(self.valve != 0.0)
        return int(moving[0]) if len(moving) else len(self.valve)


def recording_from_trace(path: str | Path) -> Recording:
    """The recording of a CAN trace (any format tools.trace reads), on the ECU's cycle (the valve
    frames' Valve_EcuCycle; a lost valve frame's cycle holds the previous command).
    IdentifyError naming the missing messages; TraceError as tools.trace raises it."""
    name = str(path)
    columns = decode_trace(path)
    present = {message for message, decoded in columns.items() if np.any(decoded.crc_ok)}
    missing = [what for message, what in NEEDED_MESSAGES.items() if message not in present]
    if missing:
        raise IdentifyError(f"{name}: the trace has no good frame of {', '.join(missing)}; record the CAN bus "
                            "with the ECU in the identification experiment (all of these messages on the bus)")
    span = trace_span(columns, name)
    signals = trace_signals(columns, name, span)
    valve_frames = columns["ValveCommand"]
    good = valve_frames.crc_ok
    if np.count_nonzero(good) < 2:
        raise IdentifyError(f"{name}: fewer than two valve frames; record the ECU's ValveCommand frames")
    sent = seconds_after(span[0], valve_frames.timestamp[good])
    # the ECU's cycle counter (16 bits) places each valve frame on the cycle grid: a lost frame
    # leaves its cycle to the previous command (the valve holds it) and the time grid straight
    counter = valve_frames.raw["Valve_EcuCycle"][good].astype(np.int64)
    cycle = np.concatenate([[0], np.cumsum(np.diff(counter) % (1 << 16))])
    ts_s = round(float(np.median(np.diff(sent) / np.maximum(np.diff(cycle), 1))), 6)  # time stamps: whole us
    held = np.maximum(np.searchsorted(cycle, np.arange(cycle[-1] + 1), side="right") - 1, 0)
    valve_command = valve_frames.physical["Valve_Command"][good].astype(np.float64)[held]
    cycles = np.rint((sent[0] + np.arange(cycle[-1] + 1) * ts_s) * 1e6) / 1e6  # whole us, as the time stamps

    def latched(series: Series | None, scale: float) -> np.ndarray:
        assert series is not None  # the messages were checked above
        latest = np.searchsorted(series.t, cycles, side="right") - 1
        return series.value[np.maximum(latest, 0)] * scale

    def delay(series: Series | None, what: str) -> float:
        """The median time (s, whole us) from the sensor frame taken for a cycle to its valve frame."""
        assert series is not None
        latest = np.searchsorted(series.t, sent, side="right") - 1
        ages = sent[latest >= 0] - series.t[latest[latest >= 0]]
        median = round(float(np.median(ages)), 6) if len(ages) else math.inf
        if not median < ts_s:
            raise IdentifyError(f"{name}: the {what} frames come {median * 1e3:.1f} ms before the valve frames, "
                                f"not within the ECU's cycle of {ts_s * 1e3:g} ms; record the bus with the sensors "
                                "sending every ECU cycle (the DBC's cycle times) and the ECU's valve frames")
        return median

    assert signals.lengths_m is not None and signals.payloads_kg is not None  # LengthLoad was checked above
    for readings, spread, unit, what in ((signals.lengths_m, MAX_LENGTH_SPREAD_M, "m", "length"),
                                         (signals.payloads_kg, MAX_LOAD_SPREAD_KG, "kg", "load")):
        low, high = float(np.min(readings.value)), float(np.max(readings.value))
        if high - low > spread:
            raise IdentifyError(f"{name}: the {what} changes during the recording ({low:g} to {high:g} {unit}, "
                                f"more than {spread:g} {unit}); record one trace per {what}, with the ladder's "
                                "length and the cage's load kept constant")
    digest = sha256_of(path)
    assert signals.length_m is not None and signals.payload_kg is not None
    return Recording(
        ts_s=ts_s, valve=valve_command, angle_rad=latched(signals.angle_deg, math.pi / 180.0),
        strain_microstrain=latched(signals.strain_microstrain, 1.0), gyro_rad_s=latched(signals.gyro_deg_s, math.pi / 180.0),
        length_m=signals.length_m, payload_kg=signals.payload_kg, source=f"{Path(path).name} sha256:{digest}", sha256=digest,
        angle_delay_s=delay(signals.angle_deg, "angle encoder"), strain_delay_s=delay(signals.strain_microstrain, "strain gauge"),
        gyro_delay_s=delay(signals.gyro_deg_s, "tip gyro"))
