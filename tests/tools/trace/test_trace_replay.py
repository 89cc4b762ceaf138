"""`ladder trace replay`: lock-step HIL traces replay bit for bit through the fixed-point
reference; one altered ECU value diverges at its cycle; what cannot be replayed is refused."""
from __future__ import annotations

import json
from pathlib import Path

import pytest

from can_io.codec import Codec
from can_io.nodes.plant import FrameFault
from test_trace_control_support import hil_trace, read_candump, reencoded, write_frames
from tools import cli
from tools.trace.errors import TraceError
from tools.trace.replay import replay_trace

VALVE, STATUS, DIAG_OBSERVER, GYRO = 0x0A0, 0x200, 0x400, 0x100
#: faults the mailboxes must see through: repeats and skips, bad CRC and DLC, silence, a late first length
FAULTS = (FrameFault("TipGyro", "repeat", 1_000_000, 1_200_000), FrameFault("StrainGauge", "crc", 1_500_000, 1_600_000),
          FrameFault("AngleEncoder", "skip", 2_000_000, 2_100_000), FrameFault("HandLever", "dlc", 2_500_000, 2_560_000),
          FrameFault("TipGyro", "silent", 3_000_000, 3_300_000), FrameFault("LengthLoad", "silent", 0, 450_000))


def faulty_run(suffix: str = ".log") -> Path:
    return hil_trace("replay_faults", suffix, duration_s=4.0, jitter_us=700, faults=FAULTS, seed=3)


def cycle_frame(frames: list[tuple[int, int, bytes]], codec: Codec, frame_id: int, k: int) -> int:
    """Index of the ValveCommand (or EcuStatus) frame of ECU cycle k."""
    message = codec.by_id[frame_id]
    signal = "Valve_EcuCycle" if frame_id == VALVE else "Status_EcuCycle"
    return next(i for i, (_, fid, data) in enumerate(frames)
                if fid == frame_id and message.as_dict(message.decode(data).values)[signal] == k)


@pytest.mark.parametrize("suffix", [".log", ".blf", ".mf4"])
def test_a_lockstep_hil_trace_with_bus_faults_replays_clean(suffix: str, capsys: pytest.CaptureFixture[str]) -> None:
    trace = faulty_run(suffix)
    assert cli.main(["trace", "replay", str(trace), "--quiet"]) == 0
    text = capsys.readouterr().out
    assert "PASS: every recorded ECU frame equals the reference's, bit for bit" in text
    result = replay_trace(trace)
    assert result.passed and result.cycles == 400 and result.law == "full"
    assert set(result.compared.values()) == {400}  # all five ECU messages of every cycle


def test_one_altered_valve_command_diverges_at_its_cycle(tmp_path: Path, codec: Codec,
                                                         capsys: pytest.CaptureFixture[str]) -> None:
    frames = read_candump(faulty_run())
    index = cycle_frame(frames, codec, VALVE, 123)
    t_us, frame_id, data = frames[index]
    recorded = codec.by_id[VALVE].as_dict(codec.by_id[VALVE].decode(data).values)["Valve_Command"]
    frames[index] = (t_us, frame_id, reencoded(codec, frame_id, data, Valve_Command=recorded + 1))
    altered = write_frames(tmp_path / "altered.log", frames)
    out = tmp_path / "replay.json"
    assert cli.main(["trace", "replay", str(altered), "--json", str(out), "--quiet"]) == 1
    text = capsys.readouterr().out
    assert f"DIVERGED at ECU cycle 123 (ValveCommand at t = {t_us / 1e6:.6f} s):" in text
    assert f"ValveCommand.Valve_Command: recorded {recorded + 1}, reference {recorded}" in text
    document = json.loads(out.read_text())
    assert document["passed"] is False and document["divergent_cycles"] == 1  # the reference does not follow it
    assert document["first_divergence"]["differences"] == [
        {"message": "ValveCommand", "signal": "Valve_Command", "recorded": recorded + 1, "reference": recorded}]


def test_a_damaged_frame_and_a_diagnostic_value_diverge(tmp_path: Path, codec: Codec) -> None:
    frames = read_candump(faulty_run())
    index = cycle_frame(frames, codec, STATUS, 50)
    t_us, frame_id, data = frames[index]
    frames[index] = (t_us, frame_id, data[:3] + bytes([data[3] ^ 0x01]) + data[4:])  # bit 24 flipped, CRC kept
    diagnostic = next(i for i in range(cycle_frame(frames, codec, VALVE, 200), len(frames))
                      if frames[i][1] == DIAG_OBSERVER)
    t_d, id_d, data_d = frames[diagnostic]
    v0 = codec.by_id[id_d].as_dict(codec.by_id[id_d].decode(data_d).values)["DiagObs_V0Hat"]
    frames[diagnostic] = (t_d, id_d, reencoded(codec, id_d, data_d, DiagObs_V0Hat=v0 - 3))
    result = replay_trace(write_frames(tmp_path / "damaged.log", frames))
    assert result.first_cycle == 50 and result.divergent_cycles == 2
    assert {(d.message, d.signal) for d in result.first_differences} == {
        ("EcuStatus", "Status_SaturationCount"), ("EcuStatus", "Status_Crc")}
    assert next(d for d in result.first_differences if d.signal == "Status_Crc").recorded is None


def test_the_observer_variant_is_taken_from_the_status(capsys: pytest.CaptureFixture[str]) -> None:
    trace = hil_trace("replay_paper_observer", observer="paper", duration_s=1.5)
    assert cli.main(["trace", "replay", str(trace), "--quiet"]) == 0
    assert "law full, observer paper (from EcuStatus)" in capsys.readouterr().out
    assert cli.main(["trace", "replay", str(trace), "--observer", "paper", "--mode", "full", "--quiet"]) == 0
    capsys.readouterr()
    assert cli.main(["trace", "replay", str(trace), "--observer", "mimo", "--quiet"]) == 2
    error = capsys.readouterr().err
    assert "--observer mimo, but the ECU's EcuStatus frames say Status_Observer 1 (paper)" in error


def test_a_trace_of_the_design_controller_diverges_with_a_hint(capsys: pytest.CaptureFixture[str]) -> None:
    trace = hil_trace("replay_design", controller="design", duration_s=1.5)
    assert cli.main(["trace", "replay", str(trace), "--quiet"]) == 1
    assert "hint: most cycles from there on diverge, as with another controller" in capsys.readouterr().out


def test_the_uncontrolled_law_is_taken_from_the_status() -> None:
    trace = hil_trace("replay_off", mode="off", duration_s=1.5)
    result = replay_trace(trace)
    assert result.passed and result.law == "off"
    with pytest.raises(TraceError, match=r"--mode full, but the ECU's EcuStatus frames say Status_Mode 0 \(off\)"):
        replay_trace(trace, mode="full")


@pytest.mark.parametrize("signal, value", [("Status_Observer", 1), ("Status_Mode", 1)])
def test_a_law_or_observer_changing_mid_trace_is_refused(signal: str, value: int, tmp_path: Path,
                                                         codec: Codec) -> None:
    frames = read_candump(faulty_run())
    start = cycle_frame(frames, codec, STATUS, 200)
    frames[start:] = [(t, fid, reencoded(codec, fid, data, **{signal: value}) if fid == STATUS else data)
                      for t, fid, data in frames[start:]]
    with pytest.raises(TraceError, match=rf"{signal} changes from \d \(\w+\) to {value} in the EcuStatus of ECU "
                                         r"cycle 200 \(t = "):
        replay_trace(write_frames(tmp_path / "joined.log", frames))


def test_a_damaged_status_frame_is_a_divergence_not_a_change_of_observer(tmp_path: Path, codec: Codec) -> None:
    frames = read_candump(faulty_run())
    index = cycle_frame(frames, codec, STATUS, 70)
    t_us, frame_id, data = frames[index]
    frames[index] = (t_us, frame_id, data[:2] + bytes([data[2] ^ 0x80]) + data[3:])  # Status_Observer, CRC kept
    result = replay_trace(write_frames(tmp_path / "damaged.log", frames))
    assert (result.observer, result.first_cycle, result.divergent_cycles) == ("mimo", 70, 1)
    assert {d.signal for d in result.first_differences} == {"Status_Observer", "Status_Crc"}


@pytest.mark.parametrize("cut, expected", [
    ("start", "the trace starts at ECU cycle 100"),
    ("valve", "ValveCommand of ECU cycle 200 missing or repeated"),
    ("status", "no EcuStatus frame of ECU cycle 300"),
    ("gyro", "latched a fresh TipGyro frame with alive counter"),
])
def test_traces_that_cannot_be_replayed_are_refused(cut: str, expected: str, tmp_path: Path, codec: Codec,
                                                    capsys: pytest.CaptureFixture[str]) -> None:
    frames = read_candump(faulty_run())
    if cut == "start":
        frames = frames[cycle_frame(frames, codec, VALVE, 100):]
    elif cut in ("valve", "status"):
        del frames[cycle_frame(frames, codec, VALVE if cut == "valve" else STATUS, 200 if cut == "valve" else 300)]
    else:  # the gyro frame latched by cycle 250: the frame just before its ValveCommand
        valve = cycle_frame(frames, codec, VALVE, 250)
        del frames[max(i for i in range(valve) if frames[i][1] == GYRO)]
    trace = write_frames(tmp_path / f"{cut}.log", frames)
    out = tmp_path / "r.json"
    assert cli.main(["trace", "replay", str(trace), "--json", str(out), "--quiet"]) == 2
    error = capsys.readouterr().err.strip()
    assert error.startswith(f"ladder trace: error: {trace}: ") and expected in error and "\n" not in error
    assert not out.exists()


def test_a_trace_of_another_bus_is_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    trace = write_frames(tmp_path / "sensors.log", [f for f in read_candump(faulty_run()) if f[1] == GYRO])
    assert cli.main(["trace", "replay", str(trace), "--quiet"]) == 2
    assert "no ValveCommand frames: replay needs" in capsys.readouterr().err
