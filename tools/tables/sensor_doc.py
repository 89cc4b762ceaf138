"""The sensor and actuator scaling section of docs/can.md, generated from the code.

Every number comes from the DBC (factor, offset, range of each signal) and from the
plant emulator (noise, the strain gauge's and the gyro's sensitivity to each bending
mode from ``plant_emulator.beam.modal_set``, the valve's k_A(phi) from
``ActuatorParams.gain_rad_s``), so a node written from the docs alone matches the
emulator. `ladder tables generate` writes it into docs/can.md, `ladder tables check`
fails when the doc differs from :func:`render`.
"""
from __future__ import annotations

import math
from pathlib import Path

from can_io.codec import Codec, load_codec
from can_io.mailbox import DEFAULT_TIMEOUT_CYCLES
from plant_emulator.beam import modal_set
from plant_emulator.params import PlantParams, load_params
from tools.tables.files import REGENERATE, marked

DOC_PATH = Path(__file__).resolve().parents[2] / "docs" / "can.md"
BEGIN = marked("<!--", "(the sensor and actuator table) -->")
END = "<!-- end of the generated sensor and actuator table -->"
#: ladder lengths (m) and payloads (kg) of the modal sensitivity table
LENGTHS_M = (12.0, 20.0, 30.0, 40.0, 53.2)
PAYLOADS_KG = (0.0, 300.0)
#: raising angles (deg) of the valve gain table
ANGLES_DEG = (-12.0, 0.0, 30.0, 65.0, 67.5, 70.0, 75.0)

#: (message, signal, physical quantity, zero and sign); scale, offset and range come from the DBC
SIGNALS: tuple[tuple[str, str, str, str], ...] = (
    ("HandLever", "Lever_Position", "hand-lever deflection (1 = full lever)",
     "0 = lever at rest; + raises the ladder, - lowers it"),
    ("HandLever", "Lever_Deadman", "deadman switch", "1 = pressed, 0 = released"),
    ("AngleEncoder", "Encoder_RaiseAngle", "raising angle phi_A of the ladder at its pivot",
     "0 = ladder horizontal; + = tip up (raising increases it)"),
    ("StrainGauge", "Strain_BaseStrain", "bending strain at the ladder base",
     "0 = the tared, deflection-free rest of power-up; + = tip deflected upwards (towards increasing phi_A) "
     "in the fundamental mode"),
    ("TipGyro", "Gyro_PitchRate", "absolute pitch rate of the tip (cage)",
     "0 = at rest (plus the bias); + = tip rotating upwards (towards increasing phi_A)"),
    ("LengthLoad", "LengthLoad_LadderLength", "extended ladder length L, pivot to tip", "0 = no length"),
    ("LengthLoad", "LengthLoad_CageLoad", "payload in the cage (the cage's own mass excluded)", "0 = empty cage"),
    ("ValveCommand", "Valve_Command", "valve command u (1 = full valve)",
     "0 = valve closed; + raises the ladder (phi_A increases), - lowers it"),
)


def _number(value: float | None) -> str:
    """A number as the DBC states it: '0.001', '3.0517578125e-05', '-32.768', '80000'; '-' if not given."""
    return "-" if value is None else f"{value:.12g}"


def _signal_table(codec: Codec, params: PlantParams) -> list[str]:
    noise, beam = params.noise, params.beam
    noise_of = {
        "Lever_Position": "none (the profile's positions are multiples of the LSB)",
        "Lever_Deadman": "none",
        "Encoder_RaiseAngle": f"{noise.angle_deg:g} deg (quantisation only)",
        "Strain_BaseStrain": f"{noise.strain_microstrain:g} ustrain, white",
        "Gyro_PitchRate": f"{noise.gyro_deg_s:g} deg/s white; bias N(0, {noise.gyro_bias_deg_s:g} deg/s) at start, "
                          f"then a random walk of {noise.gyro_drift_deg_s_per_sqrt_s:g} deg/s per sqrt(s)",
        "LengthLoad_LadderLength": f"{noise.length_m * 1000:g} mm",
        "LengthLoad_CageLoad": f"{noise.load_kg:g} kg",
        "Valve_Command": "-",
    }
    operating = {
        "Encoder_RaiseAngle": f"end stops {params.actuator.end_stop_min_deg:g} .. {params.actuator.end_stop_max_deg:g}",
        "LengthLoad_LadderLength": f"{beam.length_min_m:g} .. {beam.length_max_m:g}",
        "LengthLoad_CageLoad": f"0 .. {beam.payload_max_kg:g}",
    }
    lines = ["| signal (message) | physical quantity | unit | LSB (factor) | offset | raw type | range (DBC min .. max) "
             "| emulator's range | zero and sign | emulator's noise (1 sigma) |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for message_name, signal_name, quantity, sign in SIGNALS:
        signal = codec[message_name].message.get_signal_by_name(signal_name)
        raw_type = f"{'int' if signal.is_signed else 'uint'}{signal.length}" if signal.length > 1 else "1 bit"
        lines.append(
            f"| `{signal_name}` ({message_name}) | {quantity} | {signal.unit or '-'} | {_number(signal.scale)} "
            f"| {_number(signal.offset)} | {raw_type} | {_number(signal.minimum)} .. {_number(signal.maximum)} "
            f"| {operating.get(signal_name, 'as the DBC')} | {sign} | {noise_of[signal_name]} |")
    return lines


def _modal_table(params: PlantParams) -> list[str]:
    microstrain_per_nm = params.sensors.strain_per_moment_microstrain_per_Nm
    lines = ["| L m | payload kg | f0 Hz | f1 Hz | strain per m of v_0, ustrain/m | strain per m of v_1, ustrain/m "
             "| gyro per m/s of dv_0, deg/s per m/s | gyro per m/s of dv_1, deg/s per m/s |",
             "|---|---|---|---|---|---|---|---|"]
    for length in LENGTHS_M:
        for payload in PAYLOADS_KG:
            modes = modal_set(params.beam, length, params.beam.cage_mass_kg + payload, 2)
            strain = [microstrain_per_nm * float(sigma) for sigma in modes.sigma]
            gyro = [math.degrees(float(psi)) for psi in modes.psi]
            lines.append(f"| {length:g} | {payload:g} | {modes.freq_hz[0]:.3f} | {modes.freq_hz[1]:.3f} "
                         f"| {strain[0]:.1f} | {strain[1]:.1f} | {gyro[0]:.3f} | {gyro[1]:.3f} |")
    return lines


def _valve_table(params: PlantParams) -> list[str]:
    actuator = params.actuator
    lines = ["| phi_A deg | " + " | ".join(f"{angle:g}" for angle in ANGLES_DEG) + " |",
             "|---|" + "---|" * len(ANGLES_DEG)]
    gains = [math.degrees(actuator.gain_rad_s(math.radians(angle))) for angle in ANGLES_DEG]
    lines.append("| k_A deg/s per unit command | " + " | ".join(f"{gain:.3f}" for gain in gains) + " |")
    lines.append("| rate at u = 1, deg/s | " + " | ".join(
        f"{min(gain, actuator.max_rate_deg_s):.3f}" for gain in gains) + " |")
    return lines


def render(codec: Codec | None = None, params: PlantParams | None = None) -> str:
    """The generated section, from BEGIN to END, of the DBC ``codec`` and plant ``params``
    (None: the committed DBC and parameter file)."""
    codec = codec or load_codec()
    params = params or load_params()
    actuator, sensors = params.actuator, params.sensors
    microstrain_per_nm = sensors.strain_per_moment_microstrain_per_Nm
    full_cage = modal_set(params.beam, params.beam.length_max_m, params.beam.cage_mass_kg + params.beam.payload_max_kg, 2)
    per_mm = microstrain_per_nm * float(full_cage.sigma[0]) * 1e-3  # ustrain per mm of v_0
    valve = codec["ValveCommand"]
    valve_steps = valve.raw_ranges["Valve_Command"][1] + 1  # raw counts of a full command (2^15)
    reference_lsb = actuator.rate_at_reference_deg_s / valve_steps  # deg/s per LSB at the reference angle
    valve_timeout_ms = DEFAULT_TIMEOUT_CYCLES * valve.cycle_time_us / 1000
    return "\n".join([
        BEGIN,
        "## Sensor and actuator signals: scale, offset, range, sign",
        "",
        "Physical value = raw integer x LSB + offset (the DBC's factor and offset; raw integers are",
        "two's complement where signed). Ranges, zeros and signs are those of the DBC and of the plant",
        "emulator (`plant_emulator`, docs/plant.md); every value is *derived* (our model), generated",
        f"from the code by `{REGENERATE}` and checked by `ladder tables check`.",
        "",
        *_signal_table(codec, params),
        "",
        "**Strain gauge and gyro against the bending modes** (*derived*, the beam model of",
        "docs/plant.md). With v_i the tip deflection of bending mode i (m, positive towards",
        "increasing phi_A; mode 0 is the fundamental) and the modal factors sigma_i (N m/m) and psi_i",
        "(1/m) of `plant_emulator.beam.modal_set(beam, L, cage + payload, 2)`:",
        "",
        f"- strain (ustrain) = {microstrain_per_nm:g} ustrain/(N m) x sum_i sigma_i v_i (the base bending moment",
        "  over the section modulus, `sensors.strain_per_moment_microstrain_per_Nm`);",
        "- pitch rate (rad/s) = dphi_A + sum_i psi_i dv_i + bias: 1 deg/s per deg/s of raising rate,",
        "  plus the modal terms below.",
        "",
        f"The factors depend on length and load (cage {params.beam.cage_mass_kg:g} kg plus payload). Per metre "
        "of deflection",
        "(of deflection rate for the gyro), at the lengths and payloads of the gain schedule's range:",
        "",
        *_modal_table(params),
        "",
        f"So at {params.beam.length_max_m:g} m with a full cage, 1 mm of fundamental tip deflection reads "
        f"{per_mm:.3f} ustrain",
        f"({per_mm / sensors.strain_step_microstrain:.1f} LSB); the overtone bends the base the other way "
        "(sigma_1 < 0).",
        "",
        "**Valve** (*derived*): the command u = raw x 2^-15 drives the raising cylinder at a speed",
        "proportional to u; the raising rate it asks for is",
        f"r = clip(k_A(phi_A) x u, -{actuator.max_rate_deg_s:g}, +{actuator.max_rate_deg_s:g} deg/s) (the hydraulic "
        "flow limit), reached through a first-order lag of",
        f"tau_A = 1/(2 pi {actuator.bandwidth_hz:g} Hz) = {actuator.tau_s * 1000:.2f} ms. k_A(phi) = c / (ds/dphi), "
        "ds/dphi the cylinder's extension per radian",
        "(`ActuatorParams.cylinder_lever_arm_m`), c such that k_A("
        f"{actuator.reference_angle_deg:g} deg) = {actuator.rate_at_reference_deg_s:g} deg/s:",
        "",
        *_valve_table(params),
        "",
        f"One LSB of `Valve_Command` asks for k_A / {valve_steps} ({reference_lsb * 1000:.4f} millidegree/s at "
        f"{actuator.reference_angle_deg:g} deg). The valve",
        f"amplifier closes (u = 0) when no valid ValveCommand arrived for {DEFAULT_TIMEOUT_CYCLES} cycles "
        f"({valve_timeout_ms:g} ms).",
        END,
    ])
