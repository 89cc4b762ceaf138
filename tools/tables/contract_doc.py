"""The bus contract's tables in docs/architecture.md ("Raw bus signals"), generated from the code.

What each signal is to the firmware comes from ``can_io.contract``; raw type, factor,
unit and range from the DBC. `ladder tables generate` writes them into
docs/architecture.md, `ladder tables check` fails when the doc differs from :func:`render`.
"""
from __future__ import annotations

from pathlib import Path

from can_io.codec import Codec, load_codec
from can_io.contract import DEG_TO_RAD, DIAGNOSTICS, INPUT_MESSAGES, INPUT_SIGNALS, OUTPUT_SIGNALS, OutputSignal
from tools.tables.files import marked

DOC_PATH = Path(__file__).resolve().parents[2] / "docs" / "architecture.md"
BEGIN = marked("<!--", "(the bus contract tables) -->")
END = "<!-- end of the generated bus contract tables -->"


def _dbc_columns(codec: Codec, message: str, signal: str) -> str:
    """``| signal (message) | raw type | factor | unit | range`` of one DBC signal."""
    found = codec[message].message.get_signal_by_name(signal)
    raw_type = f"{'int' if found.is_signed else 'uint'}{found.length}" if found.length > 1 else "1 bit"
    return (f"| `{signal}` ({message}) | {raw_type} | {found.scale:.12g} | {found.unit or '-'} "
            f"| {found.minimum:.12g} .. {found.maximum:.12g}")


def _carries(signal: OutputSignal) -> str:
    if signal.source in ("counter", "timeout"):
        return f"the node's {signal.source} of {signal.item}"
    if signal.source == "cycle":
        return "the node's cycle number k"
    return f"`{signal.source}`" + (f" bit `{signal.item}`" if signal.item else "")


def render(codec: Codec | None = None) -> str:
    """The generated section, markers included."""
    codec = codec or load_codec()
    fresh = {message.name: message.fresh for message in INPUT_MESSAGES}
    lines = [BEGIN, "**Inputs** (the ECU's input messages; fresh flag: the cycle input set while the message's "
             "latched frame is fresh):", "",
             "| signal (message) | raw type | factor (physical per LSB) | unit | DBC range | meaning "
             "| fixed-point cycle input | design controller input | plant emulator's value |",
             "|---|---|---|---|---|---|---|---|---|"]
    for signal in INPUT_SIGNALS:
        factor = signal.to_design
        design = f"`{signal.design_input}`" + (" (raw 1 = True)" if factor is None else " (deg -> rad)"
                                               if factor == DEG_TO_RAD else "" if factor == 1.0 else f" (x {factor:.12g})")
        lines.append(f"{_dbc_columns(codec, signal.message, signal.signal)} | {signal.note} "
                     f"| `{signal.cycle_input}` (fresh: `{fresh[signal.message]}`) | {design} "
                     f"| `{signal.plant_value}` |")
    lines += ["", "**Outputs** (ValveCommand and EcuStatus: a field of the cycle's `CycleOutputs`, or the ECU "
              "node's own values):", "",
              "| signal (message) | raw type | factor (physical per LSB) | unit | DBC range | carries | meaning |",
              "|---|---|---|---|---|---|---|"]
    lines += [f"{_dbc_columns(codec, signal.message, signal.signal)} | {_carries(signal)} | {signal.note} |"
              for signal in OUTPUT_SIGNALS]
    lines += ["", "**Diagnostics** (the fixed-point output requantized as `shr_round(value * multiplier, shift)`; "
              "the design controller's output in the DBC's unit):", "",
              "| signal (message) | raw type | factor (physical per LSB) | unit | DBC range | fixed-point output "
              "| multiplier, shift | design controller output |",
              "|---|---|---|---|---|---|---|---|"]
    for diagnostic in DIAGNOSTICS:
        design = diagnostic.design_output + (f"[{diagnostic.design_index}]" if diagnostic.design_index >= 0 else "")
        lines.append(f"{_dbc_columns(codec, diagnostic.message, diagnostic.signal)} | `{diagnostic.fixed_output}` "
                     f"| {diagnostic.multiplier}, {diagnostic.shift} | `{design}` |")
    return "\n".join([*lines, END])
