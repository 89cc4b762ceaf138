"""Benchmark the raw CAN codec against cantools on the same frames, in one run.

Prints frames per second for decoding and encoding with ``can_io.codec`` (which also
computes or checks the E2E CRC) and with cantools' ``decode_message`` /
``encode_message`` at ``scaling=False`` (no CRC). Run: ``ladder bench codec``.
"""
from __future__ import annotations

import argparse
import random

from can_io.codec import Codec, load_codec
from can_io.dbc import load_database
from tools.bench import add_repeats, best_rate, positive_count


def _frames(codec: Codec, count: int, seed: int) -> list[tuple[int, tuple[int, ...], int, bytes]]:
    """``count`` frames over all messages: (frame id, raw values, counter, payload)."""
    rng = random.Random(seed)
    frames = []
    for index in range(count):
        message = codec.messages[index % len(codec.messages)]
        values = tuple(rng.randint(low, high) for low, high in message.raw_ranges.values())
        counter = index % 16
        frames.append((message.frame_id, values, counter, message.encode(values, counter)))
    return frames


def bench_codec(count: int = 20_000, repeats: int = 3, seed: int = 1) -> dict[str, float]:
    """Measure and print frames/s; returns them keyed ``{ours,cantools}_{decode,encode}``."""
    codec = load_codec()
    database = load_database()
    frames = _frames(codec, count, seed)
    by_id = codec.by_id
    cantools_inputs = []
    for frame_id, values, counter, data in frames:
        message = by_id[frame_id]
        signals = message.as_dict(values)
        signals[message.counter_name] = counter
        signals[message.crc_name] = data[message.e2e.crc_byte]
        cantools_inputs.append((frame_id, signals))

    def ours_decode() -> None:
        for frame_id, _, _, data in frames:
            by_id[frame_id].decode(data)

    def cantools_decode() -> None:
        for frame_id, _, _, data in frames:
            database.decode_message(frame_id, data, decode_choices=False, scaling=False)

    def ours_encode() -> None:
        for frame_id, values, counter, _ in frames:
            by_id[frame_id].encode(values, counter)

    def cantools_encode() -> None:
        for frame_id, signals in cantools_inputs:
            database.encode_message(frame_id, signals, scaling=False, strict=False)

    rates = {
        "ours_decode": best_rate(count, repeats, ours_decode),
        "cantools_decode": best_rate(count, repeats, cantools_decode),
        "ours_encode": best_rate(count, repeats, ours_encode),
        "cantools_encode": best_rate(count, repeats, cantools_encode),
    }
    print(f"raw CAN codec, {count} frames over {len(codec.messages)} messages, best of {repeats}:")
    for kind in ("decode", "encode"):
        ours, theirs = rates[f"ours_{kind}"], rates[f"cantools_{kind}"]
        print(
            f"  {kind}: can_io {ours:,.0f} frames/s (with CRC), "
            f"cantools {theirs:,.0f} frames/s (scaling=False, no CRC), ratio {ours / theirs:.1f}x"
        )
    return rates


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--frames", type=positive_count, default=20_000, metavar="N", help="frames per run (default 20000)")
    add_repeats(parser, 3, "runs, best one counts")


def run(args: argparse.Namespace) -> int:
    bench_codec(args.frames, args.repeats)
    return 0
