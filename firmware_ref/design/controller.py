"""The floating-point design controller: one call per 10 ms cycle, pure and deterministic.

Per cycle (the fixed-point twin mirrors exactly this order):

1. schedule: bilinear interpolation of every coefficient at (length, payload);
2. actuator model ``[phi_m, dphi_m]`` corrected by the encoder angle;
3. trajectory generator: lever (deadman released -> 0) times the cruise fraction at
   the reference angle -> velocity command -> reference ``z_ref``, ``nu``;
4. sensors to deflection units: ``y1 = strain * strain_to_deflection``,
   ``y2 = (gyro - dphi_m) * gyro_to_rate``; observer correction with the gain M;
5. laws (flatness.py): ``u_ff`` on the reference at mid-cycle (t_k + Ts/2, where
   the held command is exact to second order), ``u_fb`` on the v0 error at t_k; the mode
   picks what is applied; limits ``|u| <= 1`` and ``|k_A(phi) u| <= max rate``;
6. prediction: actuator model driven by the applied u; observer driven by the
   model's mean angular acceleration over the cycle.

Modes: ``off`` (the uncontrolled baseline: the lever's velocity command, the same
the trajectory generator gets, divided by k_A(phi) and passed through a valve ramp of
OFF_RAMP_PER_S; it stops at the angle window's edge by the measured angle),
``feedforward`` and ``full``.
The trajectory generator and the observer run in every mode.

``state_machine=True`` adds the firmware's mode logic (modes.py: INIT, STANDBY, ACTIVE,
no faults): the lever reaches the generator and the law the valve only in ACTIVE, as in
the fixed-point cycle. Off by default: the design model damps whatever the deadman.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

from firmware_ref.design.adaptation import StrainGainEstimator, stiffened
from firmware_ref.design.flatness import feedforward_rate, reference_base_angle
from firmware_ref.design.choices import MODES, OBSERVER_VARIANTS, Mode, ObserverVariant
from firmware_ref.design.modes import ModeLogic, ModeName
from firmware_ref.design.schedule import Schedule, load_default
from firmware_ref.design.trajectory import LEVER_FULL_RAW, TrajectoryGenerator

#: valve ramp of the uncontrolled baseline: full stroke in 0.2 s (derived)
OFF_RAMP_PER_S = 5.0


class Measurements(NamedTuple):
    """One cycle's sensor values (physical, quantized to the raw bus steps).

    lever (-1..1), deadman (True = pressed), angle_rad (encoder), strain
    (microstrain, base bending), gyro_rad_s (tip pitch rate), length_m, payload_kg.
    """

    lever: float
    deadman: bool
    angle_rad: float
    strain: float
    gyro_rad_s: float
    length_m: float
    payload_kg: float


@dataclass(frozen=True)
class ControllerConfig:
    """mode: off | feedforward | full; observer: mimo | paper; fixed_k3 (1/s^2):
    replaces the scheduled feedback gain (for studies), None = scheduled;
    state_machine: gate the lever and the valve by the firmware's mode logic (modes.py);
    adaptation: estimate the strain gauge's sensitivity g on line (adaptation.py), divide the
    strain gauge by it and take it for the stiffness factor: 1/w0^2 and kappa0 times 1/g
    (feedforward and feedback), the observer's modes at w^2 g (adaptation.stiffened), as the
    fixed-point cycle does; False: the tables' values as they are (for studies)."""

    mode: Mode = "full"
    observer: ObserverVariant = "mimo"
    fixed_k3: float | None = None
    state_machine: bool = False
    adaptation: bool = True

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise ValueError(f"controller mode {self.mode!r} is unknown: use one of {', '.join(MODES)}")
        if self.observer not in OBSERVER_VARIANTS:
            raise ValueError(f"observer {self.observer!r} is unknown: use one of {', '.join(OBSERVER_VARIANTS)}")
        if self.fixed_k3 is not None and not (math.isfinite(self.fixed_k3) and self.fixed_k3 > 0.0):
            raise ValueError(f"fixed_k3 = {self.fixed_k3!r} must be a finite gain > 0 (1/s^2), or None")


class ControlOutput(NamedTuple):
    """u: valve command applied (-1..1); u_ff, u_fb: the applied feedforward and
    feedback parts before the limit (valve units; 0 where the mode does not apply
    them); z_ref (rad, rad/s, rad/s^2, rad/s^3), nu (rad/s^4); observer estimates
    v0_hat, v1_hat (m) and offset_hat (m/s); strain_deflection: the strain gauge
    converted to deflection by the tables (m; the observer's first input, divided by
    strain_gain); reference_at_rest; state: the cycle's mode with ``state_machine``
    (INIT, STANDBY, ACTIVE), else None; strain_gain: the on-line sensitivity estimate g used
    in this cycle (1.0 without ``adaptation``)."""

    u: float
    z_ref: tuple[float, float, float, float]
    nu: float
    v0_hat: float
    v1_hat: float
    offset_hat: float
    u_ff: float
    u_fb: float
    strain_deflection: float
    reference_at_rest: bool
    state: ModeName | None = None
    strain_gain: float = 1.0


class DesignController:
    """Damping controller (float design model). ``step`` once per Ts = 10 ms."""

    def __init__(self, config: ControllerConfig = ControllerConfig(), schedule: Schedule | None = None) -> None:
        self.config = config
        self.schedule = schedule if schedule is not None else load_default()
        sched = self.schedule
        self._ts = sched.ts_s
        self._tau = sched.tau_s
        self._decay = math.exp(-sched.ts_s / sched.tau_s)
        self._coupling = sched.tau_s * (1.0 - self._decay)
        self._gain_phi, self._gain_dphi = sched.actuator_model_gains
        self._generator = TrajectoryGenerator(sched.max_rate_rad_s, *sched.angle_window_rad)
        self._ramp_step = OFF_RAMP_PER_S * sched.ts_s
        self._key: tuple[float, float] | None = None
        self._coefficients: list[float] = []
        self._started = False
        self._phi_m = self._dphi_m = 0.0
        self._x = [0.0] * 5
        self._u_off = 0.0
        self._reference_angle = 0.0
        self._modes = ModeLogic() if config.state_machine else None
        self._reset_reference = False
        self._u = 0.0
        self._strain_gain = StrainGainEstimator(sched.ts_s) if config.adaptation else None
        self._overtone = (0.0, 0.0)  # mode 1 driven by the actuator model's acceleration, uncorrected (m, m/s)

    def step(self, measurements: Measurements) -> ControlOutput:
        """One control cycle: sensors sampled at t_k -> valve command u_k."""
        m = measurements
        if not math.isfinite(m.lever + m.angle_rad + m.strain + m.gyro_rad_s + m.length_m + m.payload_kg):
            raise ValueError(f"non-finite measurement in {m!r}: every sensor value must be a finite number")
        key = (m.length_m, m.payload_kg)
        if key != self._key:  # same raw inputs give the same interpolation: reuse it
            self._coefficients = self.schedule.coefficients(m.length_m, m.payload_kg, self.config.observer)
            self._key = key
        (inv_w0_sq, kappa0, inv_l_eff, k3, strain_to_deflection, gyro_to_rate, ff_damping,
         ad00, ad01, ad10, ad11, ad22, ad23, ad32, ad33, bd0, bd1, bd2, bd3, *band,
         c_sigma, c_psi, m00, m01, m10, m11, m20, m21, m30, m31, m40, m41) = self._coefficients
        if self.config.fixed_k3 is not None:
            k3 = self.config.fixed_k3
        if not self._started:
            self._phi_m = self._reference_angle = m.angle_rad
            self._started = True
        modes = self._modes
        if self._reset_reference:  # STANDBY -> ACTIVE: the reference at rest at the encoder angle
            self._generator.reset()
            self._reference_angle = m.angle_rad
            self._reset_reference = False

        # actuator model, corrected by the encoder
        error = m.angle_rad - self._phi_m
        phi_m = self._phi_m + self._gain_phi * error
        dphi_m = self._dphi_m + self._gain_dphi * error

        # reference
        lever_on = m.deadman and (modes is None or modes.active)
        lever_raw = math.floor(m.lever * LEVER_FULL_RAW + 0.5) if lever_on else 0
        command_raw = math.floor(lever_raw * self.schedule.cruise_at(self._reference_angle) + 0.5)
        reference = self._generator.step(command_raw, m.angle_rad)
        z, nu = reference.z, reference.nu
        self._reference_angle = z[0]

        # observer correction (current estimator)
        x0, x1, x2, x3, x4 = self._x
        strain_deflection = m.strain * strain_to_deflection
        rate_deflection = (m.gyro_rad_s - dphi_m) * gyro_to_rate
        estimator = self._strain_gain
        gain = 1.0 if estimator is None else estimator.gain
        r1 = strain_deflection / gain - (x0 + c_sigma * x2)
        r2 = rate_deflection - (x1 + c_psi * x3 + x4)
        x0 += m00 * r1 + m01 * r2
        x1 += m10 * r1 + m11 * r2
        x2 += m20 * r1 + m21 * r2
        x3 += m30 * r1 + m31 * r2
        x4 += m40 * r1 + m41 * r2
        if estimator is not None:  # raw sensors: the band-pass keeps mode 0
            v1_model, dv1_model = self._overtone  # its part at f0: forced, not resonant, weighed -2 / +4
            estimator.update(strain_deflection - c_sigma * v1_model, m.gyro_rad_s * gyro_to_rate - c_psi * dv1_model,
                             m.angle_rad, gyro_to_rate, inv_w0_sq, band)
            inv_w0_sq /= gain  # the stiffness factor g: w0^2 and 1/kappa0 scale with it
            kappa0 /= gain
            ad00, ad10 = stiffened(ad00, ad10, gain)  # the observer's modes at w^2 g
            ad22, ad32 = stiffened(ad22, ad32, gain)

        # laws and limits
        ka_measured = self.schedule.ka_at(m.angle_rad)
        limit = min(1.0, self.schedule.max_rate_rad_s / ka_measured)
        mode = self.config.mode
        if mode == "off":
            low, high = self.schedule.angle_window_rad
            if (command_raw > 0 and m.angle_rad >= high) or (command_raw < 0 and m.angle_rad <= low):
                command_raw = 0  # the baseline's end-stop guard: the measured angle
            target = command_raw * self.schedule.max_rate_rad_s / (LEVER_FULL_RAW * ka_measured)
            self._u_off += max(-self._ramp_step, min(self._ramp_step, target - self._u_off))
            u_ff = u_fb = 0.0
            u = max(-limit, min(limit, self._u_off))
        else:
            mid = reference.z_mid  # the held command is exact to 2nd order at mid-cycle
            ka_reference = self.schedule.ka_at(reference_base_angle(mid, inv_w0_sq))
            tau = self._tau
            u_ff = feedforward_rate(mid, nu, tau, inv_w0_sq, ff_damping) / ka_reference
            u_fb = 0.0
            if mode == "full":
                u_fb = k3 * tau * inv_l_eff * (x0 - kappa0 * z[2]) / ka_reference
            u = max(-limit, min(limit, u_ff + u_fb))
        state = None
        if modes is not None:
            u = modes.applied(self._u, u)
            self._u, state = u, modes.mode
            self._reset_reference = modes.advance(m.deadman)

        # prediction: actuator model with the applied u, observer with its mean acceleration
        rate_command = ka_measured * u
        dphi_next = self._decay * dphi_m + (1.0 - self._decay) * rate_command
        self._phi_m = phi_m + self._coupling * dphi_m + (self._ts - self._coupling) * rate_command
        accel = (dphi_next - dphi_m) / self._ts
        self._dphi_m = dphi_next
        if estimator is not None:
            v1_model, dv1_model = self._overtone
            self._overtone = (ad22 * v1_model + ad23 * dv1_model + bd2 * accel,
                              ad32 * v1_model + ad33 * dv1_model + bd3 * accel)
        self._x = [
            ad00 * x0 + ad01 * x1 + bd0 * accel,
            ad10 * x0 + ad11 * x1 + bd1 * accel,
            ad22 * x2 + ad23 * x3 + bd2 * accel,
            ad32 * x2 + ad33 * x3 + bd3 * accel,
            x4,
        ]
        return ControlOutput(
            u=u, z_ref=z, nu=nu, v0_hat=x0, v1_hat=x2, offset_hat=x4, u_ff=u_ff, u_fb=u_fb,
            strain_deflection=strain_deflection, reference_at_rest=reference.at_rest, state=state,
            strain_gain=gain,
        )

