"""`ladder identify`: candump traces of emulated plants whose parameters differ from the committed
file by up to +-15 % (experiment.perturbed_params) -> the per-recording tables within issue 16's
bounds, the parameter file marked identified with the traces' sha256, taken by
`ladder tables generate --params`; plots; every bad trace refused with exit 2 and what to record."""
from __future__ import annotations

import contextlib
import dataclasses
import functools
import io
import hashlib
import math
import os
import re
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from can_io.codec import load_codec
from can_io.files import PARTIAL_SUFFIX
from plant_emulator.config import ConfigError
from plant_emulator.params import DEFAULT_PARAMS_PATH, load_params
from tools.cli import main
from tools.identify import params_fit
from tools.identify.experiment import (
    PlantTruth, identification_valve, perturbed_params, recording_frames, run_open_loop,
)
from tools.identify.signals import Recording
from tools.trace.synth import DEFAULT_START_US, write_candump

REPO = Path(__file__).resolve().parents[3]
LENGTHS_M, LOADS_KG, ANGLE_DEG = (53.2, 40.0, 30.0), (0.0, 300.0), 60.0
#: the frame ids of the messages the bad traces leave out or change
STRAIN_ID, LENGTH_LOAD_ID = (load_codec()[name].frame_id for name in ("StrainGauge", "LengthLoad"))


@functools.lru_cache(maxsize=None)
def emulated(length_m: float, payload_kg: float, seed: int) -> tuple[Recording, PlantTruth]:
    valve = identification_valve(load_params(), length_m, payload_kg, ANGLE_DEG)
    return run_open_loop(perturbed_params(seed), length_m, payload_kg, ANGLE_DEG, valve, seed)


def traces(folder: Path, seed: int) -> list[tuple[Path, PlantTruth]]:
    """The experiment's candump traces at LENGTHS_M x LOADS_KG on the plant of ``seed``."""
    written = []
    for length_m in LENGTHS_M:
        for payload_kg in LOADS_KG:
            recording, truth = emulated(length_m, payload_kg, seed)
            path = write_candump(folder / f"ladder_{length_m:g}m_{payload_kg:g}kg_seed{seed}.log",
                                 recording_frames(recording))
            written.append((path, truth))
    return written


@dataclasses.dataclass(frozen=True)
class Identified:
    traces: list[tuple[Path, PlantTruth]]
    out: Path
    plots: Path
    stdout: str
    code: int


@pytest.fixture(scope="module")
def identify_seed(tmp_path_factory: pytest.TempPathFactory) -> Callable[[int], Identified]:
    """`ladder identify` of the traces of the plant of a seed (run once a seed; plots for seed 1)."""
    done: dict[int, Identified] = {}

    def run(seed: int) -> Identified:
        if seed not in done:
            folder = tmp_path_factory.mktemp(f"identify{seed}")
            recorded = traces(folder, seed)
            out, plots = folder / "params" / "identified.toml", folder / "plots"  # --out's folder made
            stdout = io.StringIO()  # a module fixture cannot use capsys
            with contextlib.redirect_stdout(stdout):
                code = main(["identify", *(str(path) for path, _ in recorded), "--out", str(out), "--quiet",
                             *(["--plots", str(plots)] if seed == 1 else [])])
            done[seed] = Identified(recorded, out, plots, stdout.getvalue(), code)
        return done[seed]

    return run


@pytest.fixture(params=[1, 2], ids=lambda seed: f"seed{seed}")
def identified(request: pytest.FixtureRequest, identify_seed: Callable[[int], Identified]) -> Identified:
    return identify_seed(request.param)


@pytest.fixture
def seed1(identify_seed: Callable[[int], Identified]) -> Identified:
    return identify_seed(1)


def table_value(stdout: str, trace: Path, quantity: str) -> tuple[float, bool]:
    """(value, determined) of ``quantity`` in the printed table of ``trace``."""
    block = stdout.split(trace.name, 1)[1].split("\n\n", 1)[0]
    line = next(line for line in block.splitlines() if line.strip().startswith(quantity + " "))
    return float(line.split()[len(quantity.split())]), "not determined" not in line


def test_each_recording_is_identified_within_the_issues_bounds(identified: Identified) -> None:
    assert identified.code == 0
    for path, truth in identified.traces:
        for i in range(2):
            for quantity, true, bound in ((f"f{i}", truth.freq_hz[i], 0.02), (f"D{i}", truth.damping[i], 0.10),
                                          (f"strain gain b{i}", truth.strain_gain[i], 0.10),
                                          (f"gyro gain g{i}", truth.gyro_gain[i], 0.10)):
                value, determined = table_value(identified.stdout, path, quantity)
                if determined:
                    assert abs(value / true - 1.0) < bound, (path.name, quantity)
                else:  # only the overtone's strain gain on a short ladder may be left undetermined
                    assert quantity == "strain gain b1"
        tau_ms, _ = table_value(identified.stdout, path, "tau_A")
        assert abs(tau_ms / (truth.tau_s * 1e3) - 1.0) < 0.10
        bias, _ = table_value(identified.stdout, path, "gyro bias")
        assert abs(math.radians(bias) - truth.gyro_bias_rad_s) < 2e-4  # rad/s: 4 standard errors
        residual = re.search(r"residual RMS: strain ([0-9.e-]+) microstrain", identified.stdout.split(path.name)[1])
        assert residual and float(residual[1]) == pytest.approx(truth.params.noise.strain_microstrain, rel=0.2)


def test_the_file_loads_with_the_fitted_values_marked_identified_and_the_traces_named(identified: Identified) -> None:
    written, prior = load_params(identified.out), load_params()
    truth = identified.traces[0][1].params
    fitted = ("beam.stiffness_scale", "beam.ladder_mass_kg", "beam.cage_mass_kg",
              "sensors.strain_per_moment_microstrain_per_Nm", "damping.ratios", "actuator.bandwidth_hz",
              "actuator.rate_at_reference_deg_s")
    for key in fitted:
        section, _, name = key.partition(".")
        got, want = (np.atleast_1d(getattr(getattr(params, section), name))[:2] for params in (written, truth))
        assert np.all(np.abs(got / want - 1.0) < 0.02), key
        assert written.provenance[key] == "identified"
    assert {key: mark for key, mark in written.provenance.items() if key not in fitted} == \
        {key: mark for key, mark in prior.provenance.items() if key not in fitted}
    assert written.sources == tuple(f"{path.name} sha256:{hashlib.sha256(path.read_bytes()).hexdigest()}"
                                    for path, _ in identified.traces)
    assert not list(identified.out.parent.glob(f"*{PARTIAL_SUFFIX}"))


def test_the_plots_are_written_per_trace(seed1: Identified) -> None:
    identified = seed1
    assert sorted(identified.plots.iterdir()) == sorted(identified.plots / f"{path.name}.{suffix}" for path, _ in
                                                        identified.traces for suffix in ("response.png", "spectra.png"))
    for path, _ in identified.traces:
        for suffix in ("response.png", "spectra.png"):
            assert (identified.plots / f"{path.name}.{suffix}").read_bytes().startswith(b"\x89PNG\r\n")


def test_the_tables_are_generated_from_the_identified_file(seed1: Identified, tmp_path: Path) -> None:
    identified = seed1
    generated = tmp_path / "design_schedule.py"
    assert main(["tables", "generate", "--params", str(identified.out), "--out", str(generated), "--quiet"]) == 0
    assert identified.out.name in generated.read_text(encoding="utf-8")


def test_an_identified_file_is_a_prior(seed1: Identified, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Identified again from the same traces with the identified file as the prior: the same values
    (to 0.5 %), each trace named once."""
    identified = seed1
    again = tmp_path / "again.toml"
    argv = ["identify", *(str(path) for path, _ in identified.traces[:4]), "--out", str(again),
            "--prior", str(identified.out)]
    assert main(argv) == 0
    first, second = load_params(identified.out), load_params(again)
    assert second.sources == first.sources
    assert second.beam.stiffness_scale == pytest.approx(first.beam.stiffness_scale, rel=0.005)
    assert capsys.readouterr().out.count("identified values:") == 1


def test_a_value_marked_identified_needs_its_recordings(tmp_path: Path) -> None:
    text = DEFAULT_PARAMS_PATH.read_text(encoding="utf-8").replace('ei_base_Nm2 = "derived"', 'ei_base_Nm2 = "identified"')
    (tmp_path / "bare.toml").write_text(text, encoding="utf-8")
    with pytest.raises(ConfigError, match="beam.ei_base_Nm2 is marked identified but the file names no recording"):
        load_params(tmp_path / "bare.toml")
    (tmp_path / "named.toml").write_text(text + '\n[sources]\nrecordings = ["a.log sha256:00"]\n', encoding="utf-8")
    assert load_params(tmp_path / "named.toml").sources == ("a.log sha256:00",)


def test_an_interrupted_write_leaves_no_file(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    def interrupted(*_: object) -> None:
        raise KeyboardInterrupt

    monkeypatch.setattr(params_fit, "load_params", interrupted)
    with pytest.raises(KeyboardInterrupt):
        params_fit.write_params({"beam.stiffness_scale": 0.9}, ["a.log sha256:00"], tmp_path / "out.toml")
    assert not list(tmp_path.iterdir())


def recording_trace(folder: Path, name: str, recording: Recording, keep=lambda frame: True,
                    replace=lambda frame: frame) -> Path:
    return write_candump(folder / name, (replace(frame) for frame in recording_frames(recording) if keep(frame)))


def _shortened(recording: Recording, cycles: int) -> Recording:
    return dataclasses.replace(recording, **{name: getattr(recording, name)[:cycles] for name in
                                             ("valve", "angle_rad", "strain_microstrain", "gyro_rad_s")})


def _changing(recording: Recording, **changed: float):
    """Replaces the LengthLoad frames of the recording's second half by those of ``changed``."""
    later = {frame[0]: frame for frame in recording_frames(dataclasses.replace(recording, **changed))
             if frame[1] == LENGTH_LOAD_ID}
    middle = DEFAULT_START_US + len(recording.valve) * int(recording.ts_s * 1e6) // 2
    return lambda frame: later[frame[0]] if frame[1] == LENGTH_LOAD_ID and frame[0] > middle else frame


@functools.lru_cache(maxsize=None)
def small_sway() -> Recording:
    valve = identification_valve(load_params(), 20.0, 300.0, ANGLE_DEG) * 0.15
    return run_open_loop(perturbed_params(1), 20.0, 300.0, ANGLE_DEG, valve, 1)[0]


BAD_TRACES = {
    "no excitation": (lambda r: dict(recording=dataclasses.replace(r, valve=np.zeros_like(r.valve))),
                      "the valve command never leaves rest"),
    "ladder still": (lambda r: dict(recording=dataclasses.replace(r, angle_rad=np.full_like(r.angle_rad, r.angle_rad[0]))),
                     "no excitation reached the ladder"),
    "sway too small": (lambda r: dict(recording=small_sway()), "the sway is too small"),
    "too short": (lambda r: dict(recording=_shortened(r, 800)), "8.0 s is too short; record at least 10 s"),
    "no rest first": (lambda r: dict(recording=dataclasses.replace(r, valve=np.roll(r.valve, -150))),
                      "record at least 1 s at rest first"),
    "no strain gauge": (lambda r: dict(recording=r, keep=lambda frame: frame[1] != STRAIN_ID),
                        "no good frame of the strain gauge"),
    "no length and load": (lambda r: dict(recording=r, keep=lambda frame: frame[1] != LENGTH_LOAD_ID),
                           "no good frame of the ladder length and cage load"),
    "length changes": (lambda r: dict(recording=r, replace=_changing(r, length_m=r.length_m + 2.0)),
                       "the length changes during the recording (40 to 42 m"),
    "load changes": (lambda r: dict(recording=r, replace=_changing(r, payload_kg=r.payload_kg - 80.0)),
                     "the load changes during the recording (220 to 300 kg"),
}


@pytest.mark.parametrize("case", BAD_TRACES)
def test_a_bad_trace_says_what_recording_is_needed(case: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    change, message = BAD_TRACES[case]
    recording, _ = emulated(40.0, 300.0, 1)
    trace = recording_trace(tmp_path, "bad.log", **change(recording))
    out = tmp_path / "out.toml"
    assert main(["identify", str(trace), "--out", str(out), "--quiet"]) == 2
    error = capsys.readouterr().err
    assert error.startswith("ladder identify: error: ") and message in error and "bad.log" in error, error
    assert error.count("\n") == 1 and "Traceback" not in error
    assert not out.exists() and not list(tmp_path.glob(f"*{PARTIAL_SUFFIX}"))


@pytest.mark.parametrize("content,message", [
    (b"hello world\n", "bad.log, line 1: expected 3 fields"),
    (b"", "bad.log: the file is empty; record a trace first"),
])
def test_an_unreadable_trace_is_refused(content: bytes, message: str, tmp_path: Path,
                                        capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "bad.log").write_bytes(content)
    assert main(["identify", str(tmp_path / "bad.log"), "--out", str(tmp_path / "out.toml")]) == 2
    assert message in capsys.readouterr().err


def test_one_load_a_trace_given_twice_clashing_names_and_a_bad_prior_are_refused(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    recording, _ = emulated(20.0, 300.0, 1)
    trace = recording_trace(tmp_path, "full.log", recording)
    out = str(tmp_path / "out.toml")
    assert main(["identify", str(trace), "--out", out, "--quiet"]) == 2
    printed = capsys.readouterr()
    assert "need recordings at two cage loads at least" in printed.err
    # the table is printed first; on a 20 m ladder the overtone's strain gain is near the gauge's noise
    assert table_value(printed.out, trace, "strain gain b1")[1] is False
    assert table_value(printed.out, trace, "f1")[1] is True
    copy = tmp_path / "copy.log"
    copy.write_bytes(trace.read_bytes())
    assert main(["identify", str(trace), str(copy), "--out", out, "--quiet"]) == 2
    assert f"copy.log: the same recording as {trace} (sha256" in capsys.readouterr().err
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "full.log").write_bytes(b"")
    assert main(["identify", str(trace), str(tmp_path / "other" / "full.log"), "--out", out, "--plots",
                 str(tmp_path / "plots")]) == 2
    assert "two traces are named full.log: --plots names its files after the traces" in capsys.readouterr().err
    (tmp_path / "prior.toml").write_text("[beam]\n", encoding="utf-8")
    assert main(["identify", str(trace), "--out", out, "--prior", str(tmp_path / "prior.toml")]) == 2
    assert "prior.toml: missing required key" in capsys.readouterr().err
    with pytest.raises(SystemExit) as stopped:
        main(["identify", str(tmp_path / "absent.log"), "--out", out])
    assert stopped.value.code == 2 and "absent.log: no such file" in capsys.readouterr().err
    assert not (tmp_path / "out.toml").exists()


def modules_after(code: str) -> tuple[set[str], str]:
    """(the modules a fresh interpreter has imported after running ``code``, its stdout)."""
    probe = code + "\nimport sys\nprint(' '.join(sys.modules), file=sys.stderr)"
    result = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, cwd=REPO, timeout=60,
                            env={**os.environ, "PYTHONPATH": str(REPO)}, check=True)
    return set(result.stderr.split()), result.stdout


def test_the_verbs_help_imports_no_scientific_stack() -> None:
    modules, stdout = modules_after("from tools import cli\ntry:\n    cli.main(['identify', '--help'])\n"
                                    "except SystemExit:\n    pass")
    assert "tools.identify.cli" in modules and "usage: ladder identify" in stdout
    assert not {"scipy", "matplotlib", "tools.identify.core", "tools.trace.analyse"} & modules


def test_the_estimation_core_imports_scipy_only_to_fit() -> None:
    """The experiment and the core load without scipy (a verb that only plays the experiment does not pay it)."""
    modules, _ = modules_after("import tools.identify.experiment, tools.identify.core, tools.identify.params_fit")
    assert "tools.identify.modal" in modules and not any(module.partition(".")[0] == "scipy" for module in modules)
