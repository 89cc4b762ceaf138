"""`ladder trace monitor` on python-can's virtual bus, fed by a sender thread (bounded runs)."""
from __future__ import annotations

import io
import os
import threading
import time

import can
import pytest

from can_io.codec import Codec
from tools import cli
from tools.trace.monitor import CLEAR_SCREEN, BusMonitor, run_monitor
from tools.trace.synth import synthetic_frames

SEND_S = 0.6  # traffic the sender paces in real time; the monitor listens longer


def _send(channel: str, frames: list[tuple[int, int, bytes]], started: threading.Event) -> None:
    with can.Bus(interface="virtual", channel=channel) as bus:
        started.wait(5.0)
        begin, first = time.monotonic(), frames[0][0]
        for t_us, frame_id, data in frames:
            delay = (t_us - first) * 1e-6 - (time.monotonic() - begin)
            if delay > 0:
                time.sleep(delay)
            bus.send(can.Message(arbitration_id=frame_id, data=data, is_extended_id=False))


def test_monitor_counts_rates_errors_and_latest_values(codec: Codec) -> None:
    frames = list(synthetic_frames(codec, int(SEND_S * 1220), seed=4))
    lever = [i for i, f in enumerate(frames) if f[1] == 0x110]
    broken = lever[len(lever) // 2]
    t_us, frame_id, data = frames[broken]
    frames[broken] = (t_us, frame_id, bytes([data[0] ^ 0xFF]) + data[1:])  # CRC error
    frames.insert(broken, (t_us, 0x7E0, b"\x01"))                         # not in the DBC
    channel = f"monitor-{os.getpid()}"
    started = threading.Event()
    out = io.StringIO()
    with can.Bus(interface="virtual", channel=channel) as bus:
        sender = threading.Thread(target=_send, args=(channel, frames, started), daemon=True)
        sender.start()
        started.set()
        summary = run_monitor(bus, BusMonitor(codec, 500_000), out, duration_s=SEND_S + 0.6, refresh_s=0.25,
                              terminal=False)
        sender.join(5.0)
    stats = {m.name: m for m in summary.messages}
    assert summary.frames == len(frames)
    assert stats["HandLever"].count == len(lever) and stats["HandLever"].crc_errors == 1
    assert stats["HandLever"].counter_skips == 1  # the damaged frame is lost to the counter sequence
    assert sum(m.crc_errors for m in summary.messages) == 1 and summary.unknown_ids[0].frame_id == 0x7E0
    assert 1000 / stats["TipGyro"].cycle_mean_ms == pytest.approx(100, rel=0.1)  # 10 ms, paced by a thread
    text = out.getvalue()
    status_lines = [line for line in text.splitlines() if line.endswith("unknown IDs 1") or "frames, CRC" in line]
    assert len(status_lines) >= 3 and CLEAR_SCREEN not in text
    summary_part = text.split("summary\n", 1)[1]
    assert "HandLever" in summary_part and "0x7E0: 1" in summary_part
    assert "frame acceptance (as the ECU counts, docs/can.md): error 0, remote 0, extended 0, fd 0, unknown_id 1," in summary_part
    last_length = [f for f in frames if f[1] == 0x300][-1]
    length_raw = codec.by_id[0x300].as_dict(codec.by_id[0x300].decode(last_length[2]).values)["LengthLoad_LadderLength"]
    assert f"LengthLoad_LadderLength {length_raw / 1000:.6g} m" in summary_part


class _InterruptedBus:
    """A bus that delivers one frame, then is interrupted (Ctrl-C)."""

    def __init__(self, message: can.Message) -> None:
        self.messages = [message]

    def recv(self, timeout: float | None = None) -> can.Message | None:
        if self.messages:
            return self.messages.pop()
        raise KeyboardInterrupt


def test_ctrl_c_ends_with_the_summary_and_terminal_mode_redraws(codec: Codec) -> None:
    _, frame_id, data = next(iter(synthetic_frames(codec, 1, seed=1)))
    out = io.StringIO()
    summary = run_monitor(_InterruptedBus(can.Message(timestamp=1.0, arbitration_id=frame_id, data=data,
                                                      is_extended_id=False)),
                          BusMonitor(codec, 500_000), out, refresh_s=10.0, terminal=True)
    assert summary.frames == 1 and out.getvalue().startswith(CLEAR_SCREEN + "summary\n")
    redraw = io.StringIO()
    with can.Bus(interface="virtual", channel=f"idle-{os.getpid()}") as bus:
        run_monitor(bus, BusMonitor(codec, 500_000), redraw, duration_s=0.25, refresh_s=0.1, terminal=True)
    assert redraw.getvalue().count(CLEAR_SCREEN) >= 2


def test_cli_monitor_with_duration(capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["trace", "monitor", "-i", "virtual", "-c", f"cli-{os.getpid()}", "--duration", "0.2",
                     "--refresh", "0.1"]) == 0
    text = capsys.readouterr().out
    assert "summary\nladder trace monitor: 0." in text and "0 frames" in text
    with pytest.raises(SystemExit) as bad:
        cli.main(["trace", "monitor", "--duration", "-1"])
    assert bad.value.code == 2
