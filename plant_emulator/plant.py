"""Ladder dynamics in the vertical plane: hydraulic raising drive plus bending modes.

State x = [phi_A, dphi_A, v_0..v_{n-1}, dv_0..dv_{n-1}] (rad, rad/s, m, m/s), the v_i
being the tip deflections of the bending modes (positive towards increasing phi_A).

    r      = clip(k_A(phi_A) clip(u, -1, 1), -rate_max, rate_max)     commanded rate
    ddphi  = (r - dphi_A) / tau_A
    ddv_i  = -2 D_i w_i dv_i - w_i^2 v_i + kappa_i w_i^2 ddphi + g_i F_tip

Over each sub-step r and F_tip are held and the linear part is integrated exactly
(zero-order hold through the matrix exponential, cached per sub-step length and matrices
for all plants, applied in plain float arithmetic: zoh.py). The nonlinear parts are
evaluated at sub-step boundaries: k_A(phi), the rate clip, the end stops (angle clamped, rate zeroed, the modes take the matching impulse
dv_i += -kappa_i w_i^2 dphi_A, each arrival counted), the ladder length during
telescoping, and the tip force (at the sub-step's midpoint). Sub-steps end at most every
``max_substep_us`` and at every disturbance event, so runs are reproducible to the bit.

F_tip is the sum of the scheduled tip forces and the weight of the payload added since
the start, -(payload - initial payload) g cos(phi_A): the initial state is the tared,
deflection-free equilibrium. The disturbances (tip forces, load steps, telescoping) are
the dataclasses of disturbances.py.
"""
from __future__ import annotations

import heapq
import math
import operator

import numpy as np

from plant_emulator.beam import ModalSet, modal_set
from plant_emulator.disturbances import Disturbance, LoadStep, Telescope, TipForce
from plant_emulator.params import PlantParams
from plant_emulator.sensors import SensorState
from plant_emulator.zoh import DISCRETIZATION_CACHE_SIZE, ZohStep, shared_zoh_step

GRAVITY_M_S2 = 9.80665
DEFAULT_MAX_SUBSTEP_US = 10_000
DEFAULT_LENGTH_QUANTUM_M = 0.05


class Plant:
    """The emulated ladder: call ``set_command`` then ``advance``; read the truth or ``sensors.sample``.

    ``seed`` drives the sensor noise (``sensor_state``); the dynamics are deterministic.
    """

    def __init__(
        self,
        params: PlantParams,
        length_m: float,
        payload_kg: float,
        angle_deg: float,
        seed: int = 0,
        *,
        max_substep_us: object = DEFAULT_MAX_SUBSTEP_US,
        length_quantum_m: float = DEFAULT_LENGTH_QUANTUM_M,
    ) -> None:
        self.params = params
        beam, actuator = params.beam, params.actuator
        self._check_length(length_m, "initial ladder length")
        self._check_payload(payload_kg, "initial payload")
        if not actuator.end_stop_min_deg <= angle_deg <= actuator.end_stop_max_deg:
            raise ValueError(f"initial angle {angle_deg:g} deg is outside the end stops "
                             f"[{actuator.end_stop_min_deg:g}, {actuator.end_stop_max_deg:g}] deg")
        if not (isinstance(max_substep_us, int) and max_substep_us > 0):
            raise ValueError(f"max_substep_us = {max_substep_us!r} must be a positive integer (microseconds)")
        if not length_quantum_m > 0:
            raise ValueError(f"length_quantum_m = {length_quantum_m!r} must be > 0")
        self.n_modes = beam.mode_count
        self.damping = np.array(params.damping.ratios[: self.n_modes])
        self._tau = actuator.tau_s
        self._rate_max = actuator.max_rate_rad_s
        self._stop_low, self._stop_high = math.radians(actuator.end_stop_min_deg), math.radians(actuator.end_stop_max_deg)
        self._lever_arm_m = actuator.cylinder_lever_arm_m
        reference = math.radians(actuator.reference_angle_deg)
        self._cylinder_speed = actuator.gain_rad_s(reference) * actuator.cylinder_lever_arm_m(reference)
        self._max_substep_us: int = max_substep_us
        self._length_quantum_m = length_quantum_m

        self._t_us = 0
        self._state: list[float] = [math.radians(angle_deg)] + [0.0] * (1 + 2 * self.n_modes)
        self._command = 0.0
        self._at_stop = 0  # -1 resting on the lower stop, +1 on the upper, 0 free
        self.end_stop_hits = 0
        self._length_m = float(length_m)
        self._payload_kg = self._tare_payload_kg = float(payload_kg)
        self._payload_weight_n = 0.0  # -(payload - initial payload) g (N), the tip force over cos(phi_A)
        self._ramp: tuple[int, int, float, float] | None = None  # start_us, end_us, from_m, to_m
        self._pending: list[tuple[int, int, LoadStep | Telescope]] = []  # (time_us, order, event)
        self._boundaries: list[int] = []
        self._tip_forces: list[TipForce] = []
        self._event_order = 0
        self._steps: dict[int, ZohStep] = {}  # sub-step length (us) -> ZOH step, of the current modal set
        self._modal_length_m = self._length_m
        self._modal_key: tuple[float, ...] = ()  # (length rounded to 1e-9 m, payload kg); () before the first
        self._update_modes()
        self.sensor_state = SensorState(params, seed)

    # -- inputs -------------------------------------------------------------------------
    def set_command(self, u: float) -> None:
        """Valve command, -1..1 (clipped); held until the next call."""
        if not math.isfinite(u):
            raise ValueError(f"valve command {u!r} is not a finite number")
        self._command = min(1.0, max(-1.0, float(u)))

    def apply_disturbance(self, disturbance: Disturbance) -> None:
        """Schedule a tip force, a load step or a telescoping move (at or after ``t_us``)."""
        start = {TipForce: "start_us", LoadStep: "at_us", Telescope: "start_us"}[type(disturbance)]
        start_us = getattr(disturbance, start)
        if not isinstance(start_us, int) or start_us < self._t_us:
            raise ValueError(f"{type(disturbance).__name__}.{start} = {start_us!r} must be an integer "
                             f"time (us) not before the plant's time {self._t_us} us")
        if isinstance(disturbance, TipForce):
            if not (isinstance(disturbance.duration_us, int) and disturbance.duration_us > 0):
                raise ValueError(f"TipForce.duration_us = {disturbance.duration_us!r} must be a positive integer (us)")
            if disturbance.shape not in ("rectangle", "one_minus_cosine"):
                raise ValueError(f"TipForce.shape = {disturbance.shape!r} must be 'rectangle' or 'one_minus_cosine'")
            self._tip_forces.append(disturbance)
            self._add_boundary(disturbance.start_us + disturbance.duration_us)
        elif isinstance(disturbance, LoadStep):
            self._check_payload(disturbance.payload_kg, "LoadStep.payload_kg")
        else:
            self._check_length(disturbance.target_length_m, "Telescope.target_length_m")
            if not disturbance.rate_m_s > 0:
                raise ValueError(f"Telescope.rate_m_s = {disturbance.rate_m_s!r} must be > 0")
        if not isinstance(disturbance, TipForce):
            heapq.heappush(self._pending, (start_us, self._event_order, disturbance))
            self._event_order += 1
        self._add_boundary(start_us)

    # -- time ---------------------------------------------------------------------------
    def advance(self, dt_us: object) -> None:
        """Integrate ``dt_us`` microseconds (an int >= 0, else ValueError) with the held command.

        Sub-steps end at most every ``max_substep_us`` and at every boundary; over each the
        commanded rate (k_A, flow limit, stop) and the tip force are held and the ZOH step
        applied, all in this one method: a lock-step run advances 300 times a simulated second,
        mostly by a single sub-step.
        """
        if not isinstance(dt_us, int) or dt_us < 0:
            raise ValueError(f"advance(dt_us={dt_us!r}): dt_us must be an integer number of microseconds >= 0")
        t_us, boundaries, command = self._t_us, self._boundaries, self._command
        end_us, rate_max, stop_low, stop_high = t_us + dt_us, self._rate_max, self._stop_low, self._stop_high
        while t_us < end_us:
            if boundaries and boundaries[0] <= t_us:
                self._reach_boundary()
            step_us = end_us - t_us if end_us - t_us < self._max_substep_us else self._max_substep_us
            if boundaries and boundaries[0] - t_us < step_us:
                step_us = boundaries[0] - t_us
            state, at_stop = self._state, self._at_stop
            phi = state[0]
            if command:
                rate = self._cylinder_speed / self._lever_arm_m(phi) * command
                rate = rate if rate > -rate_max else -rate_max  # min(rate_max, max(-rate_max, rate))
                rate = rate if rate < rate_max else rate_max
            else:
                rate = 0.0
            if at_stop and rate * at_stop >= 0.0:
                rate = 0.0  # pushing into the stop: the flow goes over the relief valve
            else:
                self._at_stop = at_stop = 0
            weight = self._payload_weight_n
            force = weight * math.cos(phi) if weight else 0.0
            if self._ramp is not None or self._tip_forces:
                mid_us = t_us + 0.5 * step_us
                if self._ramp is not None:
                    self._follow_ramp(self._ramp, mid_us)
                if self._tip_forces:
                    force += sum(tip.force_n(mid_us) for tip in self._tip_forces)
            step = self._steps.get(step_us) or self._discretization(step_us)
            self._state = state = step(state, rate, force)
            self._t_us = t_us = t_us + step_us
            if at_stop:
                state[0] = stop_high if at_stop > 0 else stop_low
                state[1] = 0.0
            elif not stop_low <= state[0] <= stop_high:
                self._hit_stop(state)
        if boundaries and boundaries[0] <= t_us:
            self._reach_boundary()  # events due now show in the read-outs at once

    def _hit_stop(self, state: list[float]) -> None:
        first, dphi = 2 + self.n_modes, state[1]
        for i, impulse in enumerate(self._modal_impulse):
            state[first + i] -= impulse * dphi
        self._at_stop = 1 if state[0] > self._stop_high else -1
        state[0] = self._stop_high if self._at_stop > 0 else self._stop_low
        state[1] = 0.0
        self.end_stop_hits += 1

    # -- disturbances -------------------------------------------------------------------
    def _add_boundary(self, t_us: int) -> None:
        heapq.heappush(self._boundaries, t_us)

    def _reach_boundary(self) -> None:
        """Start the events due now and drop the tip forces that have ended."""
        while self._boundaries and self._boundaries[0] <= self._t_us:
            heapq.heappop(self._boundaries)
        while self._pending and self._pending[0][0] <= self._t_us:
            _, _, event = heapq.heappop(self._pending)
            if isinstance(event, LoadStep):
                self._payload_kg = float(event.payload_kg)
                self._payload_weight_n = -(self._payload_kg - self._tare_payload_kg) * GRAVITY_M_S2
                self._update_modes()
            else:
                rate_m_per_us = event.rate_m_s * 1e-6
                end_us = self._t_us + math.ceil(abs(event.target_length_m - self._length_m) / rate_m_per_us)
                self._ramp = (self._t_us, end_us, self._length_m, float(event.target_length_m))
                self._add_boundary(end_us)
        if self._ramp is not None and self._t_us >= self._ramp[1]:
            self._length_m = self._modal_length_m = self._ramp[3]
            self._ramp = None
            self._update_modes()
        self._tip_forces = [tip for tip in self._tip_forces if tip.start_us + tip.duration_us > self._t_us]

    def _follow_ramp(self, ramp: tuple[int, int, float, float], t_us: float) -> None:
        """Length at ``t_us`` inside ``ramp``; the modal set follows on a quantized length."""
        start_us, end_us, origin, target = ramp
        self._length_m = origin + (target - origin) * (t_us - start_us) / (end_us - start_us)
        self._modal_length_m = round(self._length_m / self._length_quantum_m) * self._length_quantum_m
        self._update_modes()

    # -- model matrices -----------------------------------------------------------------
    def _update_modes(self) -> None:
        key = (round(self._modal_length_m, 9), self._payload_kg)
        if self._modal_key == key:
            return
        self._modal_key = key
        self._steps = {}
        self.modes: ModalSet = modal_set(self.params.beam, self._modal_length_m, self.tip_mass_kg, self.n_modes)
        #: per mode, as floats for the read-outs: kappa_i w_i^2 (end-stop impulse), sigma_i, psi_i
        self._modal_impulse = tuple((self.modes.kappa * self.modes.omega**2).tolist())
        self._sigma, self._psi = tuple(self.modes.sigma.tolist()), tuple(self.modes.psi.tolist())

    def _discretization(self, dt_us: int) -> ZohStep:
        """The ZOH step over ``dt_us`` for the current modal set (zoh.py's shared cache),
        kept in this plant's own cache of the current modal set."""
        step = shared_zoh_step(self.continuous_matrices(), dt_us)
        if len(self._steps) >= DISCRETIZATION_CACHE_SIZE:
            self._steps.clear()
        self._steps[dt_us] = step
        return step

    def continuous_matrices(self) -> tuple[np.ndarray, np.ndarray]:
        """(A, B) of dx/dt = A x + B [r, F_tip] for the current modal set."""
        n, tau = self.n_modes, self._tau
        omega, kappa, gain = self.modes.omega, self.modes.kappa, self.modes.tip_force_gain
        a = np.zeros((2 + 2 * n, 2 + 2 * n))
        b = np.zeros((2 + 2 * n, 2))
        a[0, 1] = 1.0
        a[1, 1] = -1.0 / tau
        b[1, 0] = 1.0 / tau
        modes, rates = np.arange(2, 2 + n), np.arange(2 + n, 2 + 2 * n)
        a[modes, rates] = 1.0
        a[rates, modes] = -omega**2
        a[rates, rates] = -2.0 * self.damping * omega
        a[rates, 1] = -kappa * omega**2 / tau
        b[rates, 0] = kappa * omega**2 / tau
        b[rates, 1] = gain
        return a, b

    # -- truth read-outs ----------------------------------------------------------------
    @property
    def t_us(self) -> int:
        return self._t_us

    @property
    def phi(self) -> float:
        """Raising angle phi_A (rad)."""
        return self._state[0]

    @property
    def dphi(self) -> float:
        """Raising rate dphi_A (rad/s)."""
        return self._state[1]

    @property
    def v_modes(self) -> np.ndarray:
        """Tip deflection of each mode (m), a copy."""
        return np.array(self._state[2:2 + self.n_modes])

    @property
    def dv_modes(self) -> np.ndarray:
        """Tip deflection rate of each mode (m/s), a copy."""
        return np.array(self._state[2 + self.n_modes:])

    @property
    def tip_deflection(self) -> float:
        """Total tip deflection v = sum v_i (m)."""
        return sum(self._state[2:2 + self.n_modes])

    @property
    def base_moment_Nm(self) -> float:
        """Base bending moment sum sigma_i v_i (N m) relative to the tared state."""
        return sum(map(operator.mul, self._sigma, self._state[2:2 + self.n_modes]))

    @property
    def tip_pitch_rate_rad_s(self) -> float:
        """Absolute pitch rate of the tip, dphi_A + sum psi_i dv_i (rad/s)."""
        return self._state[1] + sum(map(operator.mul, self._psi, self._state[2 + self.n_modes:]))

    @property
    def state(self) -> np.ndarray:
        """[phi, dphi, v_0.., dv_0..], a copy."""
        return np.array(self._state)

    @property
    def state_list(self) -> list[float]:
        """[phi, dphi, v_0.., dv_0..] as a list of floats, a copy (a closed loop records
        it every cycle: cheaper than the array of ``state``)."""
        return self._state.copy()

    @property
    def command(self) -> float:
        return self._command

    @property
    def length_m(self) -> float:
        return self._length_m

    @property
    def payload_kg(self) -> float:
        return self._payload_kg

    @property
    def tip_mass_kg(self) -> float:
        return self.params.beam.cage_mass_kg + self._payload_kg

    # -- checks -------------------------------------------------------------------------
    def _check_length(self, length_m: float, what: str) -> None:
        beam = self.params.beam
        if not beam.length_min_m <= length_m <= beam.length_max_m:
            raise ValueError(f"{what} {length_m!r} m is outside [{beam.length_min_m:g}, {beam.length_max_m:g}] m")

    def _check_payload(self, payload_kg: float, what: str) -> None:
        beam = self.params.beam
        if not 0.0 <= payload_kg <= beam.payload_max_kg:
            raise ValueError(f"{what} {payload_kg!r} kg is outside [0, {beam.payload_max_kg:g}] kg")
