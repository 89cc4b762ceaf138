"""The parameter file's values from identifications at several lengths and loads (a prototype
of the step from modal estimates to the project's beam-model file).

The file describes a beam (plant_emulator/beam.py), not modal values, so its values are fitted
to the identifications through the same beam model: stiffness_scale, ladder mass, cage mass and
the strain sensitivity by least squares on the identified f_i, strain gains b_i and gyro gains
g_i (those :meth:`Estimate.determined` to 10 %, each weighted by its interval, at least
WEIGHT_FLOOR relative), the known payloads telling stiffness from mass; the damping ratios and
the drive's bandwidth as the interval-weighted means of D_i and tau_A; the drive's rate at the
reference angle from each k_A at its angle through the prior's cylinder geometry.
:func:`write_params` writes them into a copy of the prior's file, marked ``identified``, with
the recordings named in ``[sources] recordings``.
"""
from __future__ import annotations

import dataclasses
import json
import math
import re
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from can_io.files import staged_path
from plant_emulator.beam import modal_set
from plant_emulator.params import DEFAULT_PARAMS_PATH, SOURCES_KEY, PlantParams, load_params
from tools.identify.core import Identification
from tools.identify.estimate import Estimate
from tools.identify.signals import IdentifyError

#: the file's values fitted through the beam model, by dotted key
BEAM_KEYS = ("beam.stiffness_scale", "beam.ladder_mass_kg", "beam.cage_mass_kg",
             "sensors.strain_per_moment_microstrain_per_Nm")
#: the smallest relative standard error a residual is weighted by (the intervals of the
#: fundamental are optimistic: docs/identify.md)
WEIGHT_FLOOR = 0.002


def weighted_mean(estimates: Sequence[Estimate]) -> float:
    """The inverse-variance weighted mean of ``estimates`` (each standard error at least
    WEIGHT_FLOOR of its value)."""
    weights = np.array([1.0 / max(e.std, WEIGHT_FLOOR * abs(e.value)) ** 2 for e in estimates])
    return float(np.sum(weights * np.array([e.value for e in estimates])) / np.sum(weights))


def fit_params(identifications: Sequence[Identification], prior: PlantParams) -> dict[str, object]:
    """The overrides of ``prior`` (dotted key -> value, for plant_emulator.params.load_params)
    that fit ``identifications`` (see the module docstring). IdentifyError when fewer than two
    loads were recorded (stiffness and mass cannot be told apart)."""
    from scipy import optimize  # only when a file is fitted

    if len({round(found.payload_kg, 1) for found in identifications}) < 2:
        raise IdentifyError("the stiffness and the masses need recordings at two cage loads at least "
                            "(e.g. empty and full); record the experiment at each")
    n = prior.beam.mode_count
    nominal = np.array([prior.beam.stiffness_scale, prior.beam.ladder_mass_kg, prior.beam.cage_mass_kg,
                        prior.sensors.strain_per_moment_microstrain_per_Nm])
    targets = [(found, quantity, i, estimate)
               for found in identifications for i in range(n)
               for quantity, estimate in (("f", found.modes.freq_hz[i]), ("b", found.modes.strain_gain[i]),
                                          ("g", found.modes.gyro_gain[i]))
               if estimate.determined(0.1)]

    def residuals(log_factors: np.ndarray) -> np.ndarray:
        stiffness, ladder_mass, cage_mass, strain_per_moment = nominal * np.exp(log_factors)
        beam = dataclasses.replace(prior.beam, stiffness_scale=stiffness, ladder_mass_kg=ladder_mass,
                                   cage_mass_kg=cage_mass)
        sets = {}
        out = []
        for found, quantity, i, estimate in targets:
            key = (found.length_m, found.payload_kg)
            if key not in sets:
                sets[key] = modal_set(beam, found.length_m, cage_mass + found.payload_kg, n)
            modes = sets[key]
            model = {"f": modes.freq_hz[i], "b": strain_per_moment * modes.sigma[i] * modes.kappa[i],
                     "g": modes.psi[i] * modes.kappa[i]}[quantity]
            out.append((model / estimate.value - 1.0) / max(estimate.std / abs(estimate.value), WEIGHT_FLOOR))
        return np.array(out)

    fit = optimize.least_squares(residuals, np.zeros(len(nominal)), x_scale=0.1)
    values = nominal * np.exp(fit.x)
    overrides: dict[str, object] = dict(zip(BEAM_KEYS, values.tolist()))
    overrides["damping.ratios"] = [
        weighted_mean([found.modes.damping[i] for found in identifications if found.modes.damping[i].determined(0.1)])
        if any(found.modes.damping[i].determined(0.1) for found in identifications) else prior.damping.ratios[i]
        for i in range(n)] + list(prior.damping.ratios[n:])
    overrides["actuator.bandwidth_hz"] = 1.0 / (2.0 * math.pi * weighted_mean(
        [found.actuator.tau_s for found in identifications]))
    actuator = prior.actuator
    reference = math.radians(actuator.reference_angle_deg)
    overrides["actuator.rate_at_reference_deg_s"] = math.degrees(weighted_mean([
        Estimate(gain.value * actuator.cylinder_lever_arm_m(angle) / actuator.cylinder_lever_arm_m(reference),
                 gain.std * actuator.cylinder_lever_arm_m(angle) / actuator.cylinder_lever_arm_m(reference))
        for found in identifications for gain, angle in zip(found.actuator.gains_rad_s, found.actuator.angles_rad)]))
    return overrides


_SECTION = re.compile(r"^\[(?P<name>[a-z_.]+)\]\s*$")
_ASSIGNMENT = re.compile(r"^(?P<key>[A-Za-z_0-9]+)(?P<equals>\s*=\s*)(?P<value>[^#]*?)(?P<comment>\s*#.*)?$")
#: the first line of a file :func:`write_params` wrote (left out when such a file is the prior)
HEADER = "# Written by `ladder identify`"


def write_params(overrides: Mapping[str, object], sources: Sequence[str], out: str | Path,
                 prior_path: str | Path | None = None) -> PlantParams:
    """Write the prior's file (default: the committed one) with ``overrides`` in place, each
    overridden value's provenance ``identified``, and ``sources`` (the recordings: a trace's
    "NAME sha256:HEX") after the prior's own in ``[sources] recordings``; atomically (a
    temporary file beside ``out``, checked by loading it, then renamed: an error or Ctrl-C
    leaves no half-written file; ``out``'s folders are created). Returns the file loaded
    (ConfigError if it does not check)."""
    source = Path(prior_path if prior_path is not None else DEFAULT_PARAMS_PATH)
    recordings = list(dict.fromkeys([*load_params(source).sources, *sources]))
    lines, section = [], ""
    for line in source.read_text(encoding="utf-8").splitlines():
        header, assignment = _SECTION.match(line), _ASSIGNMENT.match(line)
        if header:
            section = header["name"]
        if section == SOURCES_KEY.partition(".")[0] or line.startswith(HEADER):
            continue  # the prior's sources are written again below, with the new ones
        if assignment and not header:
            value_key = f"{section.removeprefix('provenance.')}.{assignment['key']}"
            if value_key in overrides:
                value = '"identified"' if section.startswith("provenance.") else _toml_value(overrides[value_key])
                line = f"{assignment['key']}{assignment['equals']}{value}{assignment['comment'] or ''}"
        lines.append(line)
    while lines and not lines[-1].strip():
        lines.pop()
    table, key = SOURCES_KEY.split(".")
    text = "\n".join([f"{HEADER} from the recordings in [{table}] (the values marked identified; the others "
                      f"are {source.name}'s)", *lines, "", f"[{table}]",
                      f"{key} = [", *(f"    {json.dumps(recording, ensure_ascii=False)}," for recording in recordings),
                      "]", ""])
    Path(out).parent.mkdir(parents=True, exist_ok=True)  # as can_io.files.write_files does
    with staged_path(out) as staged:
        staged.write_text(text, encoding="utf-8")
        load_params(staged)
    return load_params(out)


def _toml_value(value: object) -> str:
    if isinstance(value, list):
        return "[" + ", ".join(repr(float(item)) for item in value) + "]"
    return repr(float(value))  # type: ignore[arg-type]
