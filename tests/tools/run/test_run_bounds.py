"""`ladder run --check` at every length: each bound judged where it is defined (n/a
elsewhere, with the reason's range); the banner names the scenario that ran;
metrics.json against its schema (ids, numeric bounds, provenance)."""
from __future__ import annotations

import hashlib
import io
import json
import math

import jsonschema
import pytest

from plant_emulator.params import DEFAULT_PARAMS_PATH
from tools.cli import main
from tools.run.metrics_file import SCHEMA, tables_sha256
from tools.run.table import Bound, Domain, Figure, judge, table_text

_BOUND = {"type": "object", "required": ["operator", "limit", "shown", "defined_for"],
          "properties": {"operator": {"enum": ["<=", ">="]}, "limit": {"type": "number"},
                         "defined_for": {"type": ["object", "null"], "required": ["min_length_m", "reason"]}}}
METRICS_SCHEMA = {
    "type": "object", "required": ["schema", "scenario", "figures", "provenance"],
    "properties": {
        "schema": {"const": SCHEMA},
        "figures": {"type": "object", "minProperties": 13, "propertyNames": {"pattern": r"^[a-z0-9_]+(\.[a-z0-9_]+)+$"},
                    "additionalProperties": {
                        "type": "object", "required": ["label", "value", "unit", "bound", "status"],
                        "properties": {"value": {"type": ["number", "null"]}, "unit": {"type": "string"},
                                       "bound": {"oneOf": [{"type": "null"}, _BOUND]},
                                       "status": {"enum": ["pass", "fail", "n/a", "reported"]}}}},
        "provenance": {"type": "object", "required": ["params_file", "params_sha256", "tables",
                                                      "committed_tables_sha256", "project_version", "seed",
                                                      "command_line"],
                       "properties": {"params_sha256": {"pattern": "^[0-9a-f]{64}$"},
                                      "committed_tables_sha256": {"pattern": "^[0-9a-f]{64}$"}}},
    },
}

#: (length m, payload kg) where --check must pass on the nominal plant: both ends of the
#: range with both loads; 46 m empty and 15 m full, where the residual ratio is n/a (notches:
#: the move leaves 13 % and 30 % of its peak); and the ridge where T0 is 2.65-2.85 s (48 m
#: full, 49.5 m 200 kg, 53.2 m empty), whose peak ratio missed 35 % (up to 36.2 %) with the
#: windows 1.28/0.64/0.32 s
RANGE = [(12.0, 0.0), (12.0, 300.0), (15.0, 300.0), (30.0, 0.0), (30.0, 300.0), (46.0, 0.0), (48.0, 300.0),
         (49.5, 200.0), (53.2, 0.0), (53.2, 300.0)]


@pytest.mark.slow
@pytest.mark.parametrize(("length_m", "payload_kg"), RANGE)
def test_check_passes_over_the_length_range(tmp_path, capsys, length_m, payload_kg):
    out = tmp_path / "run"
    code = main(["run", "--length", f"{length_m:g}", "--payload", f"{payload_kg:g}", "--check", "--no-plots",
                 "--out", str(out)])
    printed = capsys.readouterr().out
    document = json.loads((out / "metrics.json").read_text())
    jsonschema.validate(document, METRICS_SCHEMA)
    figures = document["figures"]
    assert [key for key, figure in figures.items() if figure["status"] == "fail"] == []
    assert code == 0
    for key, figure in figures.items():  # n/a exactly outside the bound's domain, with it printed
        domain = (figure["bound"] or {}).get("defined_for")
        outside = domain is not None and (length_m < domain["min_length_m"] or not domain["condition_met"])
        assert (figure["status"] == "n/a") == outside, key
        if outside:
            assert f"n/a (defined for L >= {domain['min_length_m']:g} m" in printed
    # the observer experiment runs where its bound is defined, and only there
    assert (figures["observer.improvement.mimo"]["value"] is None) == (length_m < 40.0)
    changed = [*([f"--length {length_m:g}"] if length_m != 53.2 else []),
               *([f"--payload {payload_kg:g}"] if payload_kg != 300.0 else [])]
    assert printed.startswith(f"scenario paper with {' '.join(changed)}:" if changed else "scenario paper:")


def test_metrics_json_has_its_schema_ids_bounds_and_provenance(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["run", "--length", "40", "--observer", "paper", "--seed", "3", "--no-plots", "--quiet",
                 "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    document = json.loads((out / "metrics.json").read_text())
    jsonschema.validate(document, METRICS_SCHEMA)
    assert document["scenario"] == {"length_m": 40.0, "payload_kg": 300.0, "lever": "paper_raise_65_71",
                                    "observer": "paper", "seed": 3}
    peak = document["figures"]["move.peak_ratio.full"]
    assert peak["bound"]["operator"] == "<=" and peak["bound"]["limit"] == 0.35 and peak["status"] == "pass"
    assert math.isclose(peak["value"], float(printed.split("controlled / uncontrolled")[1].split("%")[0]) / 100,
                        abs_tol=5e-4)
    provenance = document["provenance"]
    assert provenance["params_file"] == str(DEFAULT_PARAMS_PATH)
    assert provenance["params_sha256"] == hashlib.sha256(DEFAULT_PARAMS_PATH.read_bytes()).hexdigest()
    assert provenance["committed_tables_sha256"] == tables_sha256() and provenance["seed"] == 3
    assert provenance["command_line"] == (f"ladder run --length 40.0 --observer paper --seed 3 --out {out} "
                                          "--no-plots --quiet")
    # the banner names what ran; --observer paper puts its own row first
    assert printed.startswith("scenario paper with --length 40 --observer paper --seed 3: L = 40 m")
    rows = [line for line in printed.splitlines() if line.startswith("observer ")]
    assert rows[0].startswith("observer paper (structured)") and rows[1].startswith("observer mimo")


def test_a_bound_is_judged_where_it_is_defined():
    short = Domain("too short", min_length_m=30.0)
    light = Domain("light cage", max_payload_kg=50.0)
    notch = Domain("a notch", condition="residual >= 25% of its peak", condition_met=False)
    assert judge(Figure("x.ratio", "a ratio", 0.4, "", Bound("<=", 0.35, defined_for=notch)), 40.0, 0.0).note == (
        "n/a (defined for residual >= 25% of its peak)")
    assert judge(Figure("x.ratio", "a ratio", 0.4, "", Bound("<=", 0.35, defined_for=light)), 40.0, 300.0).note == (
        "n/a (defined for payload <= 50 kg)")
    figure = Figure("x.ratio", "a ratio", 0.4, "", Bound("<=", 0.35, defined_for=short))
    assert judge(figure, 20.0, 0.0).note == "n/a (defined for L >= 30 m)"
    row = judge(figure, 40.0, 0.0)
    assert row.note == "FAIL" and row.failed
    assert table_text([row]).splitlines()[-1].split() == ["a", "ratio", "40.0%", "<=", "35%", "FAIL"]
    passing = Figure("x.ratio", "a ratio", 0.3, "", figure.bound)
    assert judge(passing, 40.0, 0.0).status == "pass"
    unmeasured = Figure("x.ratio", "a ratio", math.nan, "", Bound(">=", 5.0))
    assert judge(unmeasured, 40.0, 0.0).status == "fail"  # a bound in force with no value never passes


def test_the_overtone_peak_is_found_under_a_slow_mode_whose_frequency_is_measured():
    import numpy as np

    from tools.run.experiments import overtone_peak

    t = np.arange(0.3, 25.0, 0.01)
    rng = np.random.default_rng(1)
    tau = t - t[0]
    slow = 2.0 * np.exp(-0.02 * 2 * np.pi * 0.36 * tau) * np.cos(2 * np.pi * 0.36 * tau + 0.4)
    fast = 0.1 * np.exp(-0.08 * 2 * np.pi * 1.716 * tau) * np.sin(2 * np.pi * 1.716 * tau)
    signal = 3.0 + slow + fast + 0.002 * rng.standard_normal(t.size)
    found, _ = overtone_peak(t, signal, 0.36, 0.02, 1.7, 0.08)  # the model's f1 off by 1 %: found where it is
    assert found == pytest.approx(1.716, rel=5e-3)


class _Terminal(io.StringIO):
    """A text stream that says it is a terminal, as a user's stderr does: tqdm draws on it."""

    def isatty(self) -> bool:
        return True


@pytest.mark.parametrize("quiet", [False, True])
def test_progress_is_a_bar_on_a_terminal_and_nothing_with_quiet(tmp_path, monkeypatch, capsys, quiet):
    terminal = _Terminal()
    monkeypatch.setattr("sys.stderr", terminal)
    assert main(["run", "--length", "30", "--no-plots", "--out", str(tmp_path / "run"), *(["--quiet"] * quiet)]) == 0
    drawn = terminal.getvalue()
    if quiet:
        assert drawn == ""
    else:  # the bar counts the 7 runs (no observer at 30 m) and names the one under way; it
        # redraws at most every 0.1 s, so runs already in the cache may pass undrawn
        assert "ladder run:" in drawn and "/7 [" in drawn and "lever move, mode off" in drawn
    assert "scenario paper with --length 30" in capsys.readouterr().out  # the report stays on stdout


def test_a_bound_with_its_alternative_met_passes_whatever_its_value_but_stays_n_a_outside_its_domain():
    either = Bound("<=", 0.03, shown="<= 3% or <= 5 mm", alternative_met=True)
    assert judge(Figure("x.ratio", "a ratio", 0.2, "", either), 40.0, 0.0).status == "pass"
    assert judge(Figure("x.ratio", "a ratio", 0.2, "", Bound("<=", 0.03)), 40.0, 0.0).status == "fail"
    outside = Bound("<=", 0.03, defined_for=Domain("too short", min_length_m=30.0), alternative_met=True)
    assert judge(Figure("x.ratio", "a ratio", 0.2, "", outside), 20.0, 0.0).status == "n/a"
