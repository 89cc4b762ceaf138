"""The quantized coefficient tables (tools/tables/fixed.py -> firmware_ref/generated/fixed_schedule.py).

Regeneration from the committed design file is byte-identical and the module built is the
one imported; rounding is nearest with ties toward +inf, computed
exactly; the tables hold integers only; the quantized, interpolated observer is stable
with margin on a dense grid of length and load (off-node points and beyond the grid
included) and matches the float design schedule there; the Q-format table in
docs/fixed_point.md is the one qformats.py renders.
"""
from __future__ import annotations

import math
import types

import numpy as np
import pytest

from firmware_ref.design.schedule import load_default
from firmware_ref.fixed import qformats
from firmware_ref.fixed.calibration import DEFAULT
from firmware_ref.fixed.cycle import OBSERVER_MIMO, OBSERVER_PAPER, schedule_coefficients
from firmware_ref.fixed.ops import SatCounter
from firmware_ref.fixed.qformats import COEFFICIENTS, NODE_COEFFICIENTS, QFORMATS
from firmware_ref.generated import design_schedule, fixed_schedule
from tools.tables import fixed, qformat_doc
from tools.errors import UserError

NAMES = [entry.name for entry in COEFFICIENTS]


def test_the_committed_tables_are_exactly_the_quantization_of_the_committed_design_file() -> None:
    """From the imported design module (as `ladder tables` does), never regenerated floats."""
    built = fixed.build(design_schedule, fixed.DEFAULT_SOURCE)
    assert fixed.render(built) == fixed.OUTPUT_PATH.read_text(encoding="utf-8")
    public = [{name: value for name, value in vars(module).items() if name.isupper() or name == "__doc__"}
              for module in (built, fixed_schedule)]
    assert public[0] == public[1] and list(public[0]) == list(public[1])  # the same names in the same order


def test_the_generated_module_holds_integers_only() -> None:
    def integers(value) -> bool:
        if isinstance(value, tuple):
            return all(integers(item) for item in value)
        return isinstance(value, int) and not isinstance(value, bool)

    names = {"OBSERVERS", "COEFFICIENTS"}  # the two tuples of names
    data = {name: value for name, value in vars(fixed_schedule).items() if name.isupper() and name not in names}
    assert data and all(integers(value) for value in data.values())


@pytest.mark.parametrize(("lsbs", "expected"), [
    (0.5, 1), (-0.5, 0), (1.5, 2), (-1.5, -1), (2.5, 3), (-2.5, -2), (0.49999999, 0), (-0.50000001, -1),
])
def test_quantize_rounds_to_nearest_with_ties_toward_plus_infinity(lsbs: float, expected: int) -> None:
    entry = QFORMATS["gain_phi"]
    assert fixed.quantize(lsbs * 2.0 ** -entry.fraction_length, entry, "test") == expected
    assert round(2.5) == 2  # Python's round would give ties-to-even


def test_quantize_refuses_a_value_that_does_not_fit_its_word() -> None:
    entry = QFORMATS["inv_w0_sq"]  # Q31 in int32: at most 1.0
    with pytest.raises(UserError, match=r"node X: inv_w0_sq = 1.2 s\^2 does not fit .*Q31.*qformats.py"):
        fixed.quantize(1.2, entry, "node X")
    with pytest.raises(UserError, match="not a finite number"):
        fixed.quantize(math.nan, entry, "node X")


def test_the_generator_names_the_node_of_a_coefficient_out_of_range() -> None:
    design = types.ModuleType("design_copy")
    design.__dict__.update(vars(design_schedule))
    rows = [list(row) for row in design_schedule.NODES_SHARED]
    rows[5][design_schedule.SHARED_COEFFICIENTS.index("k3")] = 5000.0
    design.NODES_SHARED = tuple(tuple(row) for row in rows)
    with pytest.raises(UserError, match=r"mimo node L = 14048 mm, load index 1: k3 = 5000"):
        fixed.build(design, "copy")


def test_known_constants() -> None:
    """Independent arithmetic: 3 deg/s, the committed windows, the Q8 mdeg LSB."""
    assert fixed_schedule.MAX_RATE == pytest.approx(3000 * 2 ** 15, abs=1)
    n1, n2, n3 = fixed_schedule.WINDOWS
    snap = 3000.0 / (1000 * n1 * n2 * n3 * 1e-6)  # mdeg/s^4 per snap count
    assert fixed_schedule.POS_DIVISOR == round(2.0 ** -8 / (snap * 1e-8 / 24.0))
    assert fixed_schedule.SNAP_SCALE == pytest.approx(snap * 2 ** 24, rel=1e-9)
    assert fixed_schedule.ANGLE_WINDOW == pytest.approx((-11000 * 256, 74000 * 256), abs=1)
    assert fixed_schedule.OFF_RAMP == round(5.0 * 0.01 * 2 ** 15)


def test_every_node_value_is_the_design_value_to_half_an_lsb() -> None:
    """Node values (no interpolation) against the design tables in the fixed units."""
    schedule, counter = load_default(), SatCounter()
    origin, shift, n_length = fixed_schedule.LENGTH_AXIS
    for i in range(n_length):
        for j in range(fixed_schedule.LOAD_AXIS[2]):
            length, load = origin + (i << shift), j << fixed_schedule.LOAD_AXIS[1]
            quantized = schedule_coefficients(counter, length, load, OBSERVER_MIMO, DEFAULT)
            design = schedule.coefficients(length / 1000.0, load / 10.0, "mimo")
            for name, raw, value in zip(NAMES, quantized, design):
                lsb = 2.0 ** -QFORMATS[name].fraction_length
                expected = value * fixed.NODE_UNIT_FACTORS.get(name, 1.0)
                assert abs(raw * lsb - expected) <= 0.5 * lsb + 1e-12 * abs(expected), (name, length, load)
    assert counter.saturations == 0


def observer_matrices(coefficients) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(Ad, M, C) stacked over the points, from raw scheduled coefficients (rows in
    COEFFICIENTS order, at least the node coefficients)."""
    c = {name: np.array([row[k] for row in coefficients], dtype=float) * 2.0 ** -QFORMATS[name].fraction_length
         for k, name in enumerate(NODE_COEFFICIENTS)}
    n = len(coefficients)
    ad = np.zeros((n, 5, 5))
    for (i, j), name in {(0, 0): "ad00", (0, 1): "ad01", (1, 0): "ad10", (1, 1): "ad11",
                         (2, 2): "ad22", (2, 3): "ad23", (3, 2): "ad32", (3, 3): "ad33"}.items():
        ad[:, i, j] = c[name]
    ad[:, 4, 4] = 1.0
    m = np.stack([np.stack([c[f"m{i}0"], c[f"m{i}1"]], axis=-1) for i in range(5)], axis=1)
    out = np.zeros((n, 2, 5))
    out[:, 0, 0], out[:, 0, 2] = 1.0, c["c_sigma"]
    out[:, 1, 1], out[:, 1, 3], out[:, 1, 4] = 1.0, c["c_psi"], 1.0
    return ad, m, out


def spectral_radius(ad: np.ndarray, m: np.ndarray, c: np.ndarray) -> np.ndarray:
    """max |eig(Ad (I - M C))| per point: the estimation error's one-cycle transition."""
    return np.max(np.abs(np.linalg.eigvals(ad @ (np.eye(5) - m @ c))), axis=-1)


@pytest.mark.parametrize("observer", [OBSERVER_MIMO, OBSERVER_PAPER], ids=["mimo", "paper"])
def test_quantized_interpolated_observer_is_stable_with_margin_on_a_dense_grid(observer: int) -> None:
    counter = SatCounter()
    points = [(length, load) for length in range(10_001, 57_000, 97) for load in range(0, 4_200, 173)]
    quantized = [schedule_coefficients(counter, length, load, observer, DEFAULT) for length, load in points]
    radius = spectral_radius(*observer_matrices(quantized))
    schedule = load_default()
    variant = fixed_schedule.OBSERVERS[observer]
    design = [schedule.coefficients(length / 1000.0, load / 10.0, variant) for length, load in points]
    scaled = [[value * fixed.NODE_UNIT_FACTORS.get(name, 1.0) * 2.0 ** QFORMATS[name].fraction_length
               for name, value in zip(NODE_COEFFICIENTS, row)] for row in design]
    design_radius = spectral_radius(*observer_matrices(scaled))
    worst = int(np.argmax(radius))
    print(f"{variant}: {len(points)} points, spectral radius at most {radius[worst]:.6f} at L = "
          f"{points[worst][0]} mm, load {points[worst][1] / 10:.1f} kg (design {design_radius.max():.6f}); "
          f"largest difference to the float schedule {np.max(np.abs(radius - design_radius)):.2e}")
    assert counter.saturations == 0
    assert np.all(radius <= 0.998)
    assert np.max(np.abs(radius - design_radius)) < 1e-6


def test_the_docs_show_the_q_format_table_of_qformats_py() -> None:
    assert qformat_doc.render() in qformat_doc.DOC_PATH.read_text(encoding="utf-8")


def test_every_q_format_entry_fits_its_word_and_names_are_unique_per_group() -> None:
    for group in qformats.GROUPS:
        names = [entry.name for entry in (*qformats.INPUTS, *qformats.OUTPUTS, *qformats.SIGNALS,
                                          *qformats.STATES, *qformats.COEFFICIENTS, *qformats.CONSTANTS)
                 if entry.group == group]
        assert len(names) == len(set(names)), group
    with pytest.raises(ValueError, match="outside its word"):
        qformats.QFormat("x", qformats.STATE, True, 8, 0, -200, 0, "1", "too wide")
