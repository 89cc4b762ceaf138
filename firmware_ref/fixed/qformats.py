"""The Q-format table of the fixed-point controller cycle: every input, output, internal
signal, state, coefficient and constant, defined once.

Each entry gives the integer word (signed or not, word length), the binary point
(fraction length: physical value = raw * 2**-fraction_length, in ``unit``) and the
declared raw range. The cycle (``cycle.py``) takes its shift counts from this table,
the table generator (``tools/tables/fixed.py``) quantizes the coefficients to it, and
the vector files and the C twin read it too.

Internal units follow the bus (docs/architecture.md): angles in millidegrees (mdeg),
so the encoder and the gyro enter without a multiplication; deflections in m. The
ranges are:

- inputs: the *plausible* range; a latched value outside it is a fault cause
  (``state_machine.py``). The word itself is the raw bus type.
- outputs, internal signals (intermediate values of one cycle) and states: the
  operating range the format is sized for (derived, headroom up to the word); the
  workspace tests check that runs stay inside it.
- coefficients and constants: the word. ``tools/tables/fixed.py`` refuses a value
  that does not fit.

Provenance: the bus words are the contract of docs/architecture.md; every range and
fraction length here is *derived* (our sizing), replaceable with the table.
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from types import MappingProxyType
from typing import Any

INPUT, OUTPUT, SIGNAL, STATE, COEFFICIENT, CONSTANT = (
    "input", "output", "signal", "state", "coefficient", "constant")
GROUPS = (INPUT, OUTPUT, SIGNAL, STATE, COEFFICIENT, CONSTANT)


def word_range(signed: bool, word_length: int) -> tuple[int, int]:
    """Smallest and largest value of a two's-complement (or unsigned) word."""
    if signed:
        return -(1 << (word_length - 1)), (1 << (word_length - 1)) - 1
    return 0, (1 << word_length) - 1


@dataclass(frozen=True)
class QFormat:
    """One integer quantity: ``raw * 2**-fraction_length`` is the value in ``unit``.

    ``minimum``/``maximum``: declared raw range (see the module doc for its meaning per
    group), inside the word. ``count`` > 1: an array of that many words.
    """

    name: str
    group: str
    signed: bool
    word_length: int
    fraction_length: int
    minimum: int
    maximum: int
    unit: str
    description: str
    count: int = 1

    def __post_init__(self) -> None:
        low, high = self.word_range
        if not low <= self.minimum <= self.maximum <= high:
            raise ValueError(f"Q format {self.name!r}: range {self.minimum}..{self.maximum} "
                             f"is empty or outside its word {low}..{high}")

    @property
    def word_range(self) -> tuple[int, int]:
        """Smallest and largest value of the word."""
        return word_range(self.signed, self.word_length)

    @property
    def type_name(self) -> str:
        """``int32``, ``uint16``, ``int20`` ...: signedness and word length."""
        return f"{'' if self.signed else 'u'}int{self.word_length}"


def _entry(group: str, name: str, word: int, fraction: int, unit: str, description: str,
           physical: tuple[int, int] | None = None, signed: bool = True, count: int = 1) -> QFormat:
    """``physical``: declared range in whole ``unit``s (scaled by 2**fraction here);
    None declares the whole word."""
    if physical is None:
        low, high = (-(1 << (word - 1)), (1 << (word - 1)) - 1) if signed else (0, (1 << word) - 1)
    else:
        low, high = physical[0] << fraction, physical[1] << fraction
    return QFormat(name, group, signed, word, fraction, low, high, unit, description, count)


def _flag(name: str, description: str) -> tuple[Any, ...]:
    """The row of a one-bit unsigned flag (for :func:`_table`)."""
    return name, 1, 0, "1", description, None, {"signed": False}


def _table(group: str, rows: tuple[tuple[Any, ...] | QFormat, ...]) -> tuple[QFormat, ...]:
    """The entries of one group, a row each: the arguments of :func:`_entry` after the
    group, ``(name, word, fraction, unit, description[, physical][, {keyword: value}])``,
    or an entry made already (a kept input or output)."""
    entries = []
    for row in rows:
        if isinstance(row, QFormat):
            entries.append(row)
            continue
        options = row[-1] if isinstance(row[-1], dict) else {}
        entries.append(_entry(group, *row[:len(row) - 1 if options else len(row)], **options))
    return tuple(entries)


# --- fixed-point families (derived sizing; headroom over the operating range) -------------
ANGLE_Q = 8          # mdeg: +-8388 deg word, 6.8e-8 rad LSB
RATE_Q = 15          # mdeg/s: +-65.5 deg/s word
ACCEL_Q = 12         # mdeg/s^2, mdeg/s^3, mdeg/s^4: +-524 deg/s^2 word
DEFLECTION_Q = 26    # m and m/s: +-32 word, 1.5e-8 LSB
COMMAND_Q = 28       # valve units before the output stage: +-8 word
VALVE_Q = 15         # valve word on the bus: 1 = full valve
RING_SIZE = 512      # trajectory history: power of two, indices wrap with a mask
BAND_Q = 29          # the band filter's coefficients: +-4 word (|p1| < 2, |b1| < 2)
SUM_Q = 20           # the strain-gain estimate's sums, (m/s)^2: +-2048 word
STRAIN_GAIN_Q = 30   # the strain-gain estimate g and 1/g: +-2 word

# --- inputs: raw bus integers (ranges: plausible, derived) ---------------------------------
INPUTS = _table(INPUT, (
    ("lever", 16, 0, "0.001 full lever", "hand lever position, +1000 = full raise", (-1000, 1000)),
    _flag("deadman", "deadman switch, 1 = pressed"),
    ("angle", 20, 0, "mdeg", "raising angle phi_A (encoder); end stops -12..75 deg +-3 deg",
     (-15000, 78000)),
    ("strain", 24, 0, "0.01 microstrain", "base bending strain, +-3000 microstrain plausible",
     (-300000, 300000)),
    ("gyro", 16, 0, "mdeg/s", "tip pitch rate", (-30000, 30000)),
    ("length", 16, 0, "mm", "extended ladder length L", (10000, 56000), {"signed": False}),
    ("load", 16, 0, "0.1 kg", "payload in the cage", (0, 5000), {"signed": False}),
    _flag("lever_fresh", "a valid HandLever frame within its timeout (lever and deadman)"),
    _flag("angle_fresh", "a valid AngleEncoder frame within its timeout"),
    _flag("strain_fresh", "a valid StrainGauge frame within its timeout"),
    _flag("gyro_fresh", "a valid TipGyro frame within its timeout"),
    _flag("length_load_fresh", "a valid LengthLoad frame within its timeout (length and load)"),
))

# --- outputs ----------------------------------------------------------------------------------
OUTPUTS = _table(OUTPUT, (
    ("valve", 16, VALVE_Q, "full valve", "valve command sent on the bus (Q15)"),
    ("mode", 2, 0, "1", "state machine: 0 INIT, 1 STANDBY, 2 ACTIVE, 3 FAULT", {"signed": False}),
    ("fault_code", 16, 0, "1", "fault bits latched since FAULT was entered (state_machine.py)",
     {"signed": False}),
    ("causes", 16, 0, "1", "fault bits detected in this cycle", {"signed": False}),
    _flag("schedule_clamped", "length or load outside the gain-schedule grid, clamped to its edge"),
    _flag("saturated", "at least one saturation in this cycle"),
    ("saturations", 32, 0, "1", "saturations since the start (stops at 2**32 - 1)", {"signed": False}),
    ("div_by_zero", 32, 0, "1", "divisions by zero since the start", {"signed": False}),
    ("u_ff", 32, COMMAND_Q, "full valve", "applied feedforward part, before the limits", (-2, 2)),
    ("u_fb", 32, COMMAND_Q, "full valve", "applied feedback part, before the limits", (-2, 2)),
    ("z1_ref", 32, ANGLE_Q, "mdeg", "reference flat output y~ at t_k", (-20000, 90000)),
    ("z2_ref", 32, RATE_Q, "mdeg/s", "reference dy~", (-6000, 6000)),
    ("z3_ref", 32, ACCEL_Q, "mdeg/s^2", "reference ddy~", (-12000, 12000)),
    ("z4_ref", 32, ACCEL_Q, "mdeg/s^3", "reference dddy~", (-48000, 48000)),
    ("nu_ref", 32, ACCEL_Q, "mdeg/s^4", "reference snap, held over the cycle", (-192000, 192000)),
    _flag("reference_at_rest", "every derivative of the reference is exactly zero"),
    ("v0_hat", 32, DEFLECTION_Q, "m", "observer: mode-0 tip deflection (corrected)", (-8, 8)),
    ("v1_hat", 32, DEFLECTION_Q, "m", "observer: mode-1 tip deflection (corrected)", (-2, 2)),
    ("offset_hat", 32, DEFLECTION_Q, "m/s", "observer: gyro offset in deflection-rate units", (-4, 4)),
    ("strain_deflection", 32, DEFLECTION_Q, "m", "strain gauge converted to deflection", (-8, 8)),
))

# --- internal signals of one cycle (cycle.py names them alike) ------------------------------
SIGNALS = _table(SIGNAL, (
    ("angle_error", 32, ANGLE_Q, "mdeg", "encoder angle - actuator model angle", (-2000, 2000)),
    ("cruise_fraction", 32, 30, "1", "cruise at the reference angle (interpolated)", (0, 1)),
    ("command", 32, 0, "0.001 cruise", "velocity command before the generator's limits",
     (-1000, 1000)),
    ("w", 32, 0, "0.001 cruise", "velocity command after the limits (enters the history)",
     (-1000, 1000)),
    ("snap_count", 32, 0, "count", "D: the three box derivatives of w (snap_scale)",
     (-8000, 8000)),
    ("z3_mid", 32, ACCEL_Q, "mdeg/s^2", "reference ddy~ at t_k + Ts/2", (-12000, 12000)),
    ("phi_ref", 32, ANGLE_Q, "mdeg", "design-model base angle on the reference (k_A lookup)",
     (-20000, 90000)),
    ("ka_measured", 32, 17, "mdeg/s", "k_A at the encoder angle", (0, 16383)),
    ("ka_reference", 32, 17, "mdeg/s", "k_A at phi_ref", (0, 16383)),
    ("limit", 32, VALVE_Q, "full valve", "command limit min(1, max rate / k_A)", (0, 1)),
    ("ff_mid_jerk", 32, ACCEL_Q, "mdeg/s^3", "dddy~ + tau snap at t_k + Ts/2 (jerk/snap part)",
     (-192000, 192000)),
    ("ff_damping_accel", 32, ACCEL_Q, "mdeg/s^2", "z3 + tau z4 at t_k + Ts/2 (the damping term's)",
     (-16000, 16000)),
    ("ff_rate", 32, RATE_Q, "mdeg/s", "k_A u_ff: the feedforward as a rate", (-12000, 12000)),
    ("v0_ref", 32, DEFLECTION_Q, "m", "reference deflection kappa0 z3_ref", (-8, 8)),
    ("fb_rate", 32, RATE_Q, "mdeg/s", "k_A u_fb: the feedback as a rate", (-12000, 12000)),
    ("off_target", 32, VALVE_Q, "full valve", "mode off: command the ramp aims at", (-3, 3)),
    ("valve_target", 32, VALVE_Q, "full valve", "command before the slew limit", (-1, 1)),
    ("rate_command", 32, RATE_Q, "mdeg/s", "k_A times the applied valve command", (-6000, 6000)),
    ("rate_error", 32, RATE_Q, "mdeg/s", "rate_command - dphi_m", (-12000, 12000)),
    ("accel_input", 32, ACCEL_Q, "mdeg/s^2", "observer input: mean ddphi_A over the cycle",
     (-250000, 250000)),
    ("strain_prediction", 32, DEFLECTION_Q, "m", "v0 + c_sigma v1", (-8, 8)),
    ("gyro_rate", 32, DEFLECTION_Q, "m/s", "(gyro - dphi_m) gyro_to_rate", (-24, 24)),
    ("gyro_prediction", 32, DEFLECTION_Q, "m/s", "dv0 + c_psi dv1 + offset", (-24, 24)),
    ("strain_residual", 32, DEFLECTION_Q, "m", "strain_deflection - strain_prediction", (-8, 8)),
    ("gyro_residual", 32, DEFLECTION_Q, "m/s", "gyro_rate - gyro_prediction", (-24, 24)),
    ("k3_inv_l_eff", 32, 25, "1/(s^2 m)", "k3 inv_l_eff at schedule update"),
    ("strain_input", 32, DEFLECTION_Q, "m", "strain-gain estimate: strain_deflection - c_sigma v1 (model)",
     (-8, 8)),
    ("gyro_input", 32, DEFLECTION_Q, "m/s", "strain-gain estimate: gyro gyro_to_rate - c_psi dv1 (model)",
     (-24, 24)),
    ("band_a", 32, DEFLECTION_Q, "m/s", "strain-gain estimate: band-passed strain rate a", (-8, 8)),
    ("band_b", 32, DEFLECTION_Q, "m/s", "strain-gain estimate: band-passed sway rate b", (-8, 8)),
))

# --- coefficients: gain-schedule tables over (length, load), interpolated bilinearly ---------
_NODE_COEFFICIENT_SPECS = (
    # name, fraction length, unit, description
    ("inv_w0_sq", 31, "s^2", "1/w0^2"),
    ("kappa0", 41, "m s^2/mdeg", "v0 per mdeg/s^2 of ddphi_A; v0_ref = kappa0 z3_ref"),
    ("inv_l_eff", 33, "1/m", "1/L_eff"),
    ("k3", 21, "1/s^2", "feedback gain on the z3 error"),
    ("strain_to_deflection", 43, "m/LSB", "m of v0 per raw strain LSB (0.01 microstrain)"),
    ("gyro_to_rate", 40, "m/mdeg", "1/psi0: m/s of dv0 per mdeg/s of gyro minus dphi"),
    ("ff_damping", 31, "s", "2 D0 / w0: the feedforward's damping rate per mdeg/s^2 of z3 + tau z4"),
    ("ad00", 30, "1", "ZOH mode-0 block, row 0"), ("ad01", 30, "s", "ZOH mode-0 block, row 0"),
    ("ad10", 29, "1/s", "ZOH mode-0 block, row 1"), ("ad11", 29, "1", "ZOH mode-0 block, row 1"),
    ("ad22", 30, "1", "ZOH mode-1 block, row 2"), ("ad23", 30, "s", "ZOH mode-1 block, row 2"),
    ("ad32", 24, "1/s", "ZOH mode-1 block, row 3"), ("ad33", 24, "1", "ZOH mode-1 block, row 3"),
    ("bd0", 44, "m s^2/mdeg", "ZOH input column, row 0"), ("bd1", 43, "m s/mdeg", "ZOH input column, row 1"),
    ("bd2", 44, "m s^2/mdeg", "ZOH input column, row 2"), ("bd3", 38, "m s/mdeg", "ZOH input column, row 3"),
    *((f"band_{section}_{name}", BAND_Q, "1", f"strain-gain estimate's band filter, {title} section: {role}")
      for section, title in (("notch", "notch at f1"), ("high", "high-pass at 0.7 f0"), ("low", "low-pass at 1.3 f0"))
      for name, role in (("b0", "b0 = b2"), ("b1", "b1"), ("p1", "p1 = -a1"), ("p2", "p2 = -a2"))),
    ("c_sigma", 27, "1", "strain row of C: v0 + c_sigma v1"),
    ("c_psi", 26, "1", "gyro row of C: dv0 + c_psi dv1 + offset"),
    ("m00", 29, "1", "observer gain, row 0 (strain)"), ("m01", 29, "s", "observer gain, row 0 (gyro)"),
    ("m10", 27, "1/s", "observer gain, row 1 (strain)"), ("m11", 27, "1", "observer gain, row 1 (gyro)"),
    ("m20", 29, "1", "observer gain, row 2 (strain)"), ("m21", 29, "s", "observer gain, row 2 (gyro)"),
    ("m30", 25, "1/s", "observer gain, row 3 (strain)"), ("m31", 25, "1", "observer gain, row 3 (gyro)"),
    ("m40", 27, "1/s", "observer gain, row 4 (strain)"), ("m41", 27, "1", "observer gain, row 4 (gyro)"),
)
#: scheduled coefficients in table order (firmware_ref/generated/fixed_schedule.py NODES)
NODE_COEFFICIENTS = tuple(spec[0] for spec in _NODE_COEFFICIENT_SPECS)
#: computed from the interpolated ones at each schedule update, appended to the cache
SCHEDULE_PRODUCTS = ("fb_gain",)

COEFFICIENTS = (
    *(_entry(COEFFICIENT, name, 32, fraction, unit, description)
      for name, fraction, unit, description in _NODE_COEFFICIENT_SPECS),
    _entry(COEFFICIENT, "fb_gain", 32, 13, "mdeg/(s m)",
           "k3 tau inv_l_eff in mdeg: feedback rate per m of v0 error (computed at schedule update)"),
)

# --- constants (generated, scalar or angle tables) ------------------------------------------
CONSTANTS = _table(CONSTANT, (
    ("ka", 32, 17, "mdeg/s", "k_A(phi): rate per unit command over the angle axis", {"count": 23}),
    ("cruise", 32, 30, "1", "reference rate at full lever / max rate, over the angle axis",
     {"count": 23}),
    ("gain_phi", 32, 30, "1", "actuator model: encoder correction of phi"),
    ("gain_dphi", 32, 30, "1/s", "actuator model: encoder correction of dphi"),
    ("one_minus_decay", 32, 30, "1", "actuator lag: 1 - exp(-Ts/tau)"),
    ("accel_per_rate", 32, 24, "1/s", "(1 - exp(-Ts/tau)) / Ts: mean ddphi per rate error"),
    ("coupling", 32, 37, "s", "tau (1 - exp(-Ts/tau)): phi per dphi over a cycle"),
    ("ts_minus_coupling", 32, 37, "s", "Ts - coupling: phi per commanded rate over a cycle"),
    ("vel_scale", 32, 47, "mdeg/s", "reference velocity per velocity count"),
    ("acc_scale", 32, 38, "mdeg/s^2", "reference acceleration per acceleration count"),
    ("jerk_scale", 32, 29, "mdeg/s^3", "reference jerk per jerk count"),
    ("snap_scale", 32, 24, "mdeg/s^4", "reference snap per snap count D"),
    ("pos_divisor", 32, 0, "1", "position counts per LSB of z1 (Q8 mdeg)", {"signed": False}),
    ("steps_per_angle", 32, 33, "1/LSB", "committed command steps per LSB of angle (Q8 mdeg)"),
    ("angle_window", 32, ANGLE_Q, "mdeg", "committed position window (end stops - margin)",
     {"count": 2}),
    ("ff_vel", 32, 43, "mdeg/s", "feedforward rate per velocity count"),
    ("ff_acc", 32, 43, "mdeg/s", "feedforward rate per acceleration count"),
    ("ff_jerk", 32, 43, "mdeg/s", "feedforward rate per jerk count (without the 1/w0^2 part)"),
    ("ff_snap", 32, 43, "mdeg/s", "feedforward rate per snap count (without the 1/w0^2 part)"),
    ("ff_jerk_snap", 32, 29, "mdeg/s^3", "jerk + tau snap at mid-cycle per snap count"),
    *((f"ff_damping_{count}", 32, 37, "mdeg/s^2", f"z3 + tau z4 at mid-cycle per {count} count")
      for count in ("acc", "jerk", "snap")),
    ("half_ts", 32, 28, "s", "Ts/2: mid-cycle angle per rate"),
    ("tau_mdeg", 32, 18, "mdeg s/rad", "tau_A * 180000/pi"),
    ("max_rate", 32, RATE_Q, "mdeg/s", "hydraulic rate limit on k_A u"),
    ("limit_numerator", 64, 32, "mdeg/s", "max rate, divided by k_A for the command limit"),
    ("off_rate_per_step", 32, RATE_Q, "mdeg/s", "mode off: rate per velocity-command step"),
    ("off_ramp", 32, VALVE_Q, "full valve", "mode off: valve ramp per cycle"),
    ("cycles_per_s", 32, 0, "1/s", "1/Ts: a per-cycle difference as a rate"),
    ("adapt_forgetting", 32, 30, "1", "strain-gain estimate: the sums' forgetting factor exp(-Ts / 3 s)"),
    ("adapt_prior", 32, SUM_Q, "(m/s)^2", "strain-gain estimate: the prior's weight w in both sums"),
    ("adapt_threshold", 32, SUM_Q, "(m/s)^2", "strain-gain estimate: sum(b b) from which g leaves 1"),
    ("adapt_reset_fraction", 32, 0, "1", "strain-gain estimate: a reset when this times |1/w0^2 - the last "
     "reset's| exceeds the last reset's (1 / the relative change)"),
    ("strain_gain_range", 32, STRAIN_GAIN_Q, "1", "strain-gain estimate: its clip (low, high)", {"count": 2}),
))

# --- states: the flat record cycle.State --------------------------------------------------------
def _kept(table: tuple[QFormat, ...], source: str, **changes: Any) -> QFormat:
    """The entry ``source`` of ``table`` as a state (a latched input, a kept output)."""
    return replace(next(entry for entry in table if entry.name == source), group=STATE, **changes)


STATES = _table(STATE, (
    ("law", 2, 0, "1", "control law: 0 off, 1 feedforward, 2 full (DBC Status_Mode)", (0, 2),
     {"signed": False}),
    ("observer", 1, 0, "1", "observer variant: 0 mimo, 1 paper", {"signed": False}),
    _kept(OUTPUTS, "mode"),
    _kept(OUTPUTS, "fault_code"),
    ("valid_cycles", 8, 0, "1", "consecutive cycles without a fault cause (capped)",
     {"signed": False}),
    ("pending", 2, 0, "1", "restarts for the next cycle: bit 0 estimators, bit 1 reference",
     {"signed": False}),
    *(_kept(INPUTS, entry.name, description=f"latched {entry.description}")
      for entry in INPUTS if not entry.name.endswith("_fresh")),
    *(_entry(STATE, f"{frame}_stale", 8, 0, "1", f"consecutive cycles without a fresh {frame} frame",
             signed=False) for frame in ("lever", "angle", "strain", "gyro", "length_load")),
    *(_kept(INPUTS, name, name=f"prev_{name}", description=f"latched {name} of the previous cycle")
      for name in ("angle", "length", "load")),
    ("sched_length", 32, 0, "mm", "length of the last schedule update (-1: none)", (-1, 65535)),
    ("sched_load", 32, 0, "0.1 kg", "load of the last schedule update (-1: none)", (-1, 65535)),
    _kept(OUTPUTS, "schedule_clamped"),
    *(replace(entry, name=f"sched_{entry.name}", group=STATE, description=f"interpolated {entry.description}")
      for entry in COEFFICIENTS),
    ("phi_m", 32, ANGLE_Q, "mdeg", "actuator model: angle", (-20000, 90000)),
    ("dphi_m", 32, RATE_Q, "mdeg/s", "actuator model: rate", (-6000, 6000)),
    ("v0", 32, DEFLECTION_Q, "m", "observer state v0 (predicted)", (-8, 8)),
    ("dv0", 32, DEFLECTION_Q, "m/s", "observer state dv0 (predicted)", (-8, 8)),
    ("v1", 32, DEFLECTION_Q, "m", "observer state v1 (predicted)", (-2, 2)),
    ("dv1", 32, DEFLECTION_Q, "m/s", "observer state dv1 (predicted)", (-8, 8)),
    ("offset", 32, DEFLECTION_Q, "m/s", "observer state: gyro offset", (-4, 4)),
    ("history", 16, 0, "0.001 cruise",
     "trajectory: velocity commands w, ring of RING_SIZE (>= the windows' sum + 1)", (-1000, 1000),
     {"count": RING_SIZE}),
    ("head", 16, 0, "1", "trajectory: ring index of the newest command", {"signed": False}),
    ("idle_cycles", 16, 0, "1",
     "trajectory: consecutive zero commands, capped at the windows' sum + 1 (= at rest)", {"signed": False}),
    ("jerk", 32, 0, "count", "trajectory: jerk count (jerk_scale), at most 2000 N3",
     (-200000, 200000)),
    ("accel", 32, 0, "count", "trajectory: acceleration count (acc_scale), at most 2000 N2 N3",
     (-8000000, 8000000)),
    ("vel", 32, 0, "count", "trajectory: velocity count (vel_scale), at most 6000 N1 N2 N3",
     (-1600000000, 1600000000)),
    ("pos", 64, 0, "count", "trajectory: position count since the anchor (pos_divisor)",
     (-(1 << 45), 1 << 45)),
    ("committed", 32, 0, "step", "trajectory: sum of w since the anchor", (-4000000, 4000000)),
    ("committed_lo", 32, 0, "step", "trajectory: window, lowest committed sum",
     (-4000000, 4000000)),
    ("committed_hi", 32, 0, "step", "trajectory: window, highest committed sum",
     (-4000000, 4000000)),
    ("anchor", 32, ANGLE_Q, "mdeg", "trajectory: angle the reference started from at rest",
     (-20000, 90000)),
    ("ref_angle", 32, ANGLE_Q, "mdeg", "z1_ref of the previous cycle (cruise lookup)",
     (-20000, 90000)),
    _kept(OUTPUTS, "valve", description="valve command of the previous cycle"),
    ("u_off", 32, VALVE_Q, "full valve", "mode off: ramped command", (-1, 1)),
    ("overtone_v1", 32, DEFLECTION_Q, "m", "strain-gain estimate: mode-1 model v1, uncorrected", (-2, 2)),
    ("overtone_dv1", 32, DEFLECTION_Q, "m/s", "strain-gain estimate: mode-1 model dv1, uncorrected", (-8, 8)),
    ("adapt_phase", 2, 0, "1", "strain-gain estimate: 0 after a restart, 1 holding (a stale sensor or FAULT), "
     "2 running", (0, 2), {"signed": False}),
    ("adapt_strain", 32, DEFLECTION_Q, "m", "strain-gain estimate: strain_input of the last update", (-8, 8)),
    ("adapt_gyro", 32, DEFLECTION_Q, "m/s", "strain-gain estimate: gyro_input of the last update", (-24, 24)),
    ("adapt_gyro_first", 32, DEFLECTION_Q, "m/s", "strain-gain estimate: gyro_input of the first update",
     (-24, 24)),
    _kept(INPUTS, "angle", name="adapt_angle", description="strain-gain estimate: latched angle of the last update"),
    ("band_a_states", 32, DEFLECTION_Q, "m/s", "strain-gain estimate: the strain chain's sections, s1 s2 each",
     (-16, 16), {"count": 8}),
    ("band_b_states", 32, DEFLECTION_Q, "m/s", "strain-gain estimate: the sway-rate chain's sections, s1 s2 each",
     (-16, 16), {"count": 8}),
    ("sum_ab", 32, SUM_Q, "(m/s)^2", "strain-gain estimate: sum(a b), forgotten", (-1024, 1024)),
    ("sum_bb", 32, SUM_Q, "(m/s)^2", "strain-gain estimate: sum(b b), forgotten", (0, 1024)),
    ("strain_gain", 32, STRAIN_GAIN_Q, "1", "strain-gain estimate g (the strain gauge's sensitivity / the model's)"),
    ("inv_strain_gain", 32, STRAIN_GAIN_Q, "1", "1/g"),
    ("reset_inv_w0_sq", 32, 31, "s^2", "strain-gain estimate: the scheduled 1/w0^2 of the last reset"),
    _kept(OUTPUTS, "saturations"),
    _kept(OUTPUTS, "div_by_zero"),
))

#: the groups in table order
TABLES = (INPUTS, OUTPUTS, SIGNALS, STATES, COEFFICIENTS, CONSTANTS)
_ALL = tuple(entry for table in TABLES for entry in table)
#: every entry by name; a state named like an input or output (its latched or kept
#: value) has the same word and is found under that input or output
QFORMATS = MappingProxyType({entry.name: entry for entry in reversed(_ALL)})


def fraction(name: str) -> int:
    """Fraction length of the named entry."""
    return QFORMATS[name].fraction_length


def _check_shared_names() -> None:
    seen: dict[str, QFormat] = {}
    for entry in _ALL:
        other = seen.setdefault(entry.name, entry)
        if (other.signed, other.word_length, other.fraction_length) != \
                (entry.signed, entry.word_length, entry.fraction_length):
            raise ValueError(f"Q format {entry.name!r} is defined twice with different words")


_check_shared_names()
