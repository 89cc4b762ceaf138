"""Speed of the fixed-point operators (firmware_ref.fixed.ops): ns per call.

Run: ``ladder bench ops [--repeats N] [--calls N]``. Each figure is the
median over repeats of the mean over ``calls`` calls, timeit loop overhead included.
Two comparison rows justify design choices: the same ``sat`` with a module-level
counter instead of the explicit ``SatCounter`` (the rejected option), and
``mul_requant`` on numpy int64 scalars converted with ``int()`` (the ops take plain ints). Each fused operator is
timed next to the composition it is defined by (same operands), with the ratio.
"""
from __future__ import annotations

import argparse
import statistics
import timeit

import numpy as np

from firmware_ref.fixed import ops
from tools.bench import add_repeats, positive_count

_SIGNED_WORD = {bits: (-(1 << (bits - 1)), (1 << (bits - 1)) - 1) for bits in range(1, 33)}
_module_saturations = 0


def _sat_module_counter(x: int, bits: int) -> int:
    """ops.sat with a module-level counter: the alternative to passing SatCounter."""
    global _module_saturations
    lo, hi = _SIGNED_WORD[bits]
    if lo <= x and x <= hi:
        return x
    _module_saturations += 1
    return hi if x > hi else lo


#: label -> statement timed; names from the namespace built in bench_ops
CASES = {
    "sat (in range)": "sat(st, 12345, 16)",
    "sat (saturating)": "sat(st, 123456, 16)",
    "sat, module-level counter (in range)": "sat_module(12345, 16)",
    "sat, module-level counter (saturating)": "sat_module(123456, 16)",
    "shr_floor": "shr_floor(-123456789, 15)",
    "shr_round": "shr_round(-123456789, 15)",
    "shl_sat": "shl_sat(st, -12345, 4, 32)",
    "mul_requant": "mul_requant(st, 12345, -23456, 15, 32)",
    "mul_requant, int() of numpy int64 scalars": "mul_requant(st, int(np_a), int(np_b), 15, 32)",
    "mac": "mac(123456789012, 12345, -23456)",
    "add_sat": "add_sat(st, 12345, -23456, 32)",
    "abs_sat": "abs_sat(st, -12345, 32)",
    "div_trunc": "div_trunc(st, -123456789, 4567, 32)",
    "clamp": "clamp(12345, -32768, 32767)",
    "interp": "interp(-100000, 300000, 1234, 12)",
    "locate_breakpoint": "locate_breakpoint(41234, 12, 16)",
}

#: fused operator -> (its call, the composition it is defined by: statements, the last one
#: an expression giving the result), operands of the cycle's size
FUSED = {
    "mac2": ("mac2(123456789012, 12345, -23456, 34567, 45678)",
             "mac(mac(123456789012, 12345, -23456), 34567, 45678)"),
    "mac3": ("mac3(0, 12345, -23456, 34567, 45678, -56789, 67890)",
             "mac(mac(mac(0, 12345, -23456), 34567, 45678), -56789, 67890)"),
    "requant": ("requant(st, -123456789012, 20, 32)", "sat(st, shr_round(-123456789012, 20), 32)"),
    "dot2_requant": ("dot2_requant(st, 123456789, 1 << 29, 287393057, -45678, 29, 32)",
                     "sat(st, shr_round(mac(mac(0, 123456789, 1 << 29), 287393057, -45678), 29), 32)"),
    "dot3_requant": ("dot3_requant(st, 12345678, 1 << 29, 44803086, -456789, -2547739, 567890, 29, 32)",
                     "sat(st, shr_round(mac(mac(mac(0, 12345678, 1 << 29), 44803086, -456789), -2547739, 567890),"
                     " 29), 32)"),
    "interp2": ("interp2(17761873, 18882258, 22684506, 24248294, 1500, 11, 700, 10)",
                "interp(interp(17761873, 18882258, 700, 10), interp(22684506, 24248294, 700, 10), 1500, 11)"),
    "interp_table": ("interp_table(st, table, 16640000, -3145728, 20)",
                     "index, frac = locate_breakpoint(sub_sat(st, 16640000, -3145728, 32), 20, len(table))\n"
                     "interp(table[index], table[index + 1], frac, 20)"),
}


def _value(statements: str, namespace: dict[str, object]) -> object:
    """The value of the last line of ``statements`` after running the others."""
    *setup, last = statements.splitlines()
    scope = dict(namespace)
    exec("\n".join(setup), scope)
    return eval(last, scope)


def _ns_per_call(statement: str, namespace: dict[str, object], repeats: int, calls: int) -> float:
    timer = timeit.Timer(statement, globals=namespace)
    return statistics.median(timer.repeat(repeat=repeats, number=calls)) / calls * 1e9


def bench_ops(repeats: int = 7, calls: int = 100_000) -> dict[str, float]:
    """Print and return ns per call for each case in CASES and each fused operator and
    its composition in FUSED (``"<name> composition"``), medians of ``repeats``."""
    namespace = {name: getattr(ops, name) for name in dir(ops) if not name.startswith("_")}
    namespace.update(st=ops.SatCounter(), sat_module=_sat_module_counter,
                     np_a=np.int64(12345), np_b=np.int64(-23456), table=tuple(range(0, 23_000_000, 1_000_000)))
    figures: dict[str, float] = {}
    width = max(map(len, [*CASES, *FUSED]))
    print(f"fixed-point ops, ns per call (median of {repeats} x {calls} calls)")
    for label, statement in CASES.items():
        figures[label] = _ns_per_call(statement, namespace, repeats, calls)
        print(f"  {label:<{width}}  {figures[label]:7.1f}")
    print("fused operators, ns per call, and the composition they are defined by")
    for name, (fused, composition) in FUSED.items():
        if _value(fused, namespace) != _value(composition, namespace):
            raise RuntimeError(f"bench_fixed_ops: {name} and its composition disagree on the benchmark operands")
        figures[name] = _ns_per_call(fused, namespace, repeats, calls)
        figures[f"{name} composition"] = _ns_per_call(composition, namespace, repeats, calls)
        print(f"  {name:<{width}}  {figures[name]:7.1f}  (composition {figures[f'{name} composition']:7.1f}, "
              f"{figures[f'{name} composition'] / figures[name]:.2f}x)")
    return figures


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_repeats(parser, 7, "repeats, median counts")
    parser.add_argument("--calls", type=positive_count, default=100_000, metavar="N",
                        help="calls per repeat (default 100000)")


def run(args: argparse.Namespace) -> int:
    bench_ops(args.repeats, args.calls)
    return 0
