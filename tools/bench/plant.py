"""Speed of the plant emulator (``ladder bench plant``): plant + sensors per 10 ms cycle,
the same while telescoping, and the beam's modal sets on a grid, of the build imported and
(when plant_emulator is compiled) of its sources in a subprocess; printed, not a test."""
from __future__ import annotations

import argparse
import dataclasses
import json
import time

import numpy as np

from firmware_ref.period import TS_US
from plant_emulator.beam import modal_set
from plant_emulator.lever import named_profile
from plant_emulator.params import PlantParams, load_params
from plant_emulator.plant import Plant, Telescope
from plant_emulator.sensors import sample
from tools import argtypes
from tools.bench import interpreted_json
from tools.native.groups import PLANT

LATENCY_US = 1_000


def _closed_loop_cycles(plant: Plant, cycles: int) -> float:
    """Wall seconds for ``cycles`` control cycles: sample, command (lever), advance latency + rest."""
    lever = named_profile("overtone_rich")
    start = time.perf_counter()
    for k in range(cycles):
        sample(plant)
        plant.advance(LATENCY_US)
        plant.set_command(lever.at(k * TS_US).position)
        plant.advance(TS_US - LATENCY_US)
    return time.perf_counter() - start


def measure(params: PlantParams | None = None, simulated_s: float = 60.0) -> dict[str, float]:
    """Plant + sensors per 10 ms cycle, during telescoping, beam grid, of the build imported."""
    params = params or load_params()
    cycles = int(simulated_s * 1e6 / TS_US)
    steady = _closed_loop_cycles(Plant(params, 53.2, 300.0, 40.0, seed=1), cycles)
    telescoping_plant = Plant(params, 20.0, 300.0, 40.0, seed=1)
    telescoping_plant.apply_disturbance(Telescope(start_us=0, target_length_m=50.0, rate_m_s=0.5))
    telescoping = _closed_loop_cycles(telescoping_plant, cycles)
    fresh_beam = dataclasses.replace(params.beam, stiffness_scale=params.beam.stiffness_scale * (1 + 1e-12))
    start = time.perf_counter()
    for length in np.linspace(params.beam.length_min_m, params.beam.length_max_m, 40):
        for mass in np.linspace(params.beam.cage_mass_kg, params.beam.cage_mass_kg + params.beam.payload_max_kg, 4):
            modal_set(fresh_beam, length, mass, params.beam.mode_count)
    grid = time.perf_counter() - start
    return {
        "plant_sensors_us_per_cycle": steady / cycles * 1e6,
        "plant_sensors_real_time_factor": simulated_s / steady,
        "telescoping_us_per_cycle": telescoping / cycles * 1e6,
        "beam_grid_40x4_s": grid,
    }


def benchmark(params: PlantParams | None = None, simulated_s: float = 60.0) -> dict[str, float]:
    """Measure and print: plant + sensors per 10 ms cycle, during telescoping, beam grid, of the
    build imported and, when plant_emulator is compiled, of its sources (``interpreted <figure>``)."""
    figures = measure(params, simulated_s)
    if PLANT.implementation == "compiled":
        interpreted = interpreted_json("plant", "--seconds", repr(simulated_s))
        figures |= {f"interpreted {name}": value for name, value in interpreted.items()}

    def also(name: str, unit_format: str) -> str:
        key = f"interpreted {name}"
        return f" (interpreted: {format(figures[key], unit_format)})" if key in figures else ""

    print(f"plant_emulator {PLANT.implementation}")
    print(f"plant + sensors, 10 ms cycle (1 ms latency): {figures['plant_sensors_us_per_cycle']:.1f} us/cycle"
          f"{also('plant_sensors_us_per_cycle', '.1f')} = {figures['plant_sensors_real_time_factor']:.0f}x real time")
    print(f"same while telescoping 20 -> 50 m at 0.5 m/s: {figures['telescoping_us_per_cycle']:.1f} us/cycle"
          f"{also('telescoping_us_per_cycle', '.1f')}")
    print(f"beam modal sets on a 40 x 4 (L, tip mass) grid: {figures['beam_grid_40x4_s'] * 1e3:.0f} ms (interpreted, "
          "numpy/scipy)")
    return figures


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--seconds", type=argtypes.positive_seconds, default=60.0, help="simulated seconds per figure (default 60)")
    parser.add_argument("--json", action="store_true",
                        help="print the figures of the imported build as one JSON object instead")


def run(args: argparse.Namespace) -> int:
    if args.json:
        print(json.dumps(measure(simulated_s=args.seconds)))
    else:
        benchmark(simulated_s=args.seconds)
    return 0
