"""The report of a campaign (``OUT/report.html`` and its PNGs) from its results, ``OUT/runs.parquet``.

What it shows, from the rows alone (one a run: its inputs, every figure of ``ladder run`` by
id, ``pass.<figure>`` True / False / None where the bound is not defined, ``pass``):

- the counts: runs, passed, failed, n/a (no bound defined for the run);
- every figure: min / median / max over the runs that measured it, and its pass / fail / n/a counts;
- pass maps over (length, load), one panel per uncertainty label, the share of runs passing
  as the cell's colour and the failing count written in it (the other axes aggregated);
- a histogram of every bounded figure, with its bound;
- the worst cases: for each bounded figure the run with the worst margin to its bound and the
  first failing runs by margin, each written as a scenario file (``OUT/worst/<figure>-<key>.toml``)
  with the one ``ladder run --scenario`` command that reproduces it.

The figures' labels, units and bounds are those of ``ladder run`` (tools.run.acceptance); the
pass verdicts are the rows' own (the campaign judged them where they ran). Also written: a text
summary (``OUT/summary.txt``, :func:`summary_text`) and Markdown tables for
docs/controller.md (``OUT/figures.md``, :func:`markdown_tables`). Every file is written
atomically; ``OUT/worst`` is replaced as a whole.
"""
from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from can_io.files import staged_folder, write_files
from tools.campaign.runs import Run, Scalar
from tools.errors import UserError
from tools.figures import GRID_ALPHA, png_bytes

import matplotlib.pyplot as plt  # noqa: E402  (after tools.figures has chosen the backend)
import numpy as np  # noqa: E402

if TYPE_CHECKING:
    from tools.core.scenario import Scenario
    from tools.run.table import Bound, Figure

#: the columns of every campaign row besides its inputs, figures, verdicts and provenance
META_COLUMNS = ("index", "key", "seed", "pass")
#: the inputs every report needs (the pass maps' axes and panels)
REQUIRED_INPUTS = ("length_m", "payload_kg", "uncertainty")
PASS_PREFIX = "pass."
PROVENANCE_PREFIX = "provenance."
#: an axis of the pass maps with more distinct values than this is binned (Monte Carlo draws)
MAX_MAP_CELLS = 12
#: the panels of the pass maps at most: further uncertainty labels share the last panel
MAX_MAP_PANELS = 12
#: the bins of a histogram, over the values and the bound
HISTOGRAM_BINS = 30
#: the failing runs listed per figure besides its worst run
FAILING_LISTED = 5
#: the key digits in a worst case's file name
KEY_DIGITS = 12
#: the results file of a campaign's folder and the report's files in it
RESULTS_NAME = "runs.parquet"
PAGE_NAME = "report.html"
MAPS_NAME = "pass_maps.png"
HISTOGRAMS_NAME = "histograms.png"
SUMMARY_NAME = "summary.txt"
MARKDOWN_NAME = "figures.md"
WORST_FOLDER = "worst"


@dataclass(frozen=True)
class Results:
    """A campaign's rows, sorted by index, and what their columns are: ``inputs`` (input
    names), ``figures`` (figure ids), ``bounded`` (the figures with a verdict column),
    ``values`` (figure id -> float64 per row, NaN where not measured), ``verdicts``
    (figure id or ``pass`` -> True / False / None per row), ``provenance`` (name -> the
    distinct values)."""

    path: Path
    rows: list[dict[str, Any]]
    inputs: tuple[str, ...]
    figures: tuple[str, ...]
    bounded: tuple[str, ...]
    values: dict[str, np.ndarray]
    verdicts: dict[str, list[bool | None]]
    provenance: dict[str, tuple[str, ...]]

    def run(self, position: int) -> Run:
        """The Run of the row at ``position`` (its index, inputs, key and seed as stored)."""
        row = self.rows[position]
        inputs: dict[str, Scalar] = {name: row[name] for name in self.inputs}
        return Run(int(row["index"]), inputs, str(row["key"]), int(row["seed"]))

    def uncertainties(self) -> list[str]:
        """The uncertainty labels in the order of their first run."""
        return list(dict.fromkeys(str(row["uncertainty"]) for row in self.rows))


def load_results(path: Path) -> Results:
    """The rows of a campaign's results file (Parquet); UserError when it is missing, not
    Parquet, empty or not a campaign's (the columns every row has are missing)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    hint = "run `ladder campaign SPEC.toml` to make it (it writes OUT/runs.parquet)"
    if not path.is_file():
        raise UserError(f"campaign results {path}: {'is a folder' if path.is_dir() else 'no such file'}; {hint}")
    try:
        table = pq.read_table(path)
    except (pa.ArrowException, OSError) as error:
        raise UserError(f"campaign results {path}: not a Parquet file ({error}); {hint}") from None
    names = table.column_names
    missing = [name for name in (*META_COLUMNS, *REQUIRED_INPUTS) if name not in names]
    if missing:
        raise UserError(f"campaign results {path}: not a campaign's results (no column {', '.join(missing)}); {hint}")
    if table.num_rows == 0:
        raise UserError(f"campaign results {path}: no runs in it; {hint}")
    rows = sorted(table.to_pylist(), key=lambda row: row["index"])
    verdict_names = [name[len(PASS_PREFIX):] for name in names if name.startswith(PASS_PREFIX)]
    values = {name: np.array([math.nan if row[name] is None else float(row[name]) for row in rows])
              for name in names if "." in name and not name.startswith((PASS_PREFIX, PROVENANCE_PREFIX))}
    # the figures some run measured (a campaign without the spectrum or a bus fault has no values there)
    figures = tuple(name for name, column in values.items() if np.isfinite(column).any() or np.isinf(column).any())
    verdict_names = [name for name in verdict_names if name in figures or name not in values]
    inputs = tuple(name for name in names if "." not in name and name not in META_COLUMNS)
    unknown = [name for name in verdict_names if name not in figures]
    if unknown:
        raise UserError(f"campaign results {path}: verdict column pass.{unknown[0]} has no figure column {unknown[0]}; "
                        f"{hint}")
    return Results(
        path, rows, inputs, figures, tuple(verdict_names), {name: values[name] for name in figures},
        {name: [_verdict(row[column]) for row in rows]
         for name, column in {**{name: PASS_PREFIX + name for name in verdict_names}, "pass": "pass"}.items()},
        {name[len(PROVENANCE_PREFIX):]: tuple(dict.fromkeys(str(row[name]) for row in rows))
         for name in names if name.startswith(PROVENANCE_PREFIX)})


def _verdict(value: Any) -> bool | None:
    return None if value is None else bool(value)


def figure_catalogue() -> dict[str, Figure]:
    """Every figure of a campaign's row by id, with its label, unit and bound: those of
    ``acceptance.run_figures`` and ``bus_figures`` (the one definition) for a run with nothing
    measured (``evaluate.figure_template``). A bound relative to another figure of the run (the
    strain ratio's) has a NaN limit."""
    from tools.campaign.evaluate import figure_template

    return {figure.key: figure for figure in figure_template("mimo")}


def margin(value: float, bound: Bound | None) -> float:
    """How far ``value`` lies inside its bound, relative to the limit (0.2: 20 % of the limit to
    spare, negative: outside); NaN without a bound, a finite limit or a value."""
    if bound is None or not (math.isfinite(bound.limit) and math.isfinite(value)):
        return math.nan
    spare = bound.limit - value if bound.operator == "<=" else value - bound.limit
    return spare / abs(bound.limit) if bound.limit else spare


def _format(value: float, figure: Figure | None) -> str:
    from tools.run.table import format_value

    if figure is None:
        return "-" if math.isnan(value) else f"{value:.4g}"
    return format_value(value, figure.unit)


def _shown(figure: Figure | None) -> str:
    from tools.run.table import shown_bound

    return "" if figure is None else shown_bound(figure.bound, figure.unit)


@dataclass(frozen=True)
class FigureStats:
    """One figure over the campaign: min / median / max of its measured values, and its verdicts."""

    figure_id: str
    label: str
    bound: str
    low: float
    median: float
    high: float
    measured: int
    passed: int
    failed: int
    undefined: int


def figure_stats(results: Results, catalogue: Mapping[str, Figure]) -> list[FigureStats]:
    """The statistics of every figure, bounded ones first (in the results' column order)."""
    stats = []
    for name in sorted(results.figures, key=lambda name: name not in results.bounded):
        values = results.values[name]
        finite = values[np.isfinite(values)]
        verdicts = results.verdicts.get(name, [])
        figure = catalogue.get(name)
        stats.append(FigureStats(
            name, figure.label if figure is not None else name, _shown(figure) if name in results.bounded else "",
            *((float(finite.min()), float(np.median(finite)), float(finite.max())) if finite.size else (math.nan,) * 3),
            int(finite.size), verdicts.count(True), verdicts.count(False), verdicts.count(None)))
    return stats


@dataclass(frozen=True)
class Counts:
    """Runs in all, passed (every defined bound met), failed, n/a (no bound defined for the run)."""

    runs: int
    passed: int
    failed: int
    undefined: int


def counts(results: Results) -> Counts:
    """The campaign's counts from the rows' ``pass`` and verdicts."""
    undefined = [all(results.verdicts[name][position] is None for name in results.bounded)
                 for position in range(len(results.rows))]
    overall = results.verdicts["pass"]
    passed = sum(1 for ok, none in zip(overall, undefined) if ok is True and not none)
    failed = sum(1 for ok, none in zip(overall, undefined) if ok is False)
    return Counts(len(results.rows), passed, failed, len(results.rows) - passed - failed)


@dataclass(frozen=True)
class WorstCase:
    """A run shown for a figure: the figure's worst margin, or one of its failing runs."""

    figure_id: str
    position: int
    value: float
    margin: float
    passed: bool
    worst: bool
    scenario_file: Path
    #: the run's controller (``ladder run --controller``; design when the row names none)
    controller: str = "design"


def worst_cases(results: Results, catalogue: Mapping[str, Figure], out: Path) -> list[WorstCase]:
    """For each bounded figure: the run with the worst margin among the runs where its bound is
    defined (a failing run before any passing one), then the other failing runs, the first
    :data:`FAILING_LISTED` by margin. ``scenario_file``: where the report writes its scenario."""
    cases = []
    for name in results.bounded:
        figure = catalogue.get(name)
        verdicts = results.verdicts[name]
        values = results.values[name]
        judged = [position for position, verdict in enumerate(verdicts) if verdict is not None]

        def order(position: int) -> tuple[bool, float, int]:
            spare = margin(float(values[position]), figure.bound if figure is not None else None)
            return verdicts[position] is True, math.inf if math.isnan(spare) else spare, position

        ranked = sorted(judged, key=order)
        failing = [position for position in ranked if verdicts[position] is False]
        shown = ranked[:1] + [position for position in failing if position != ranked[0]][:FAILING_LISTED]
        for rank, position in enumerate(shown):
            key = str(results.rows[position]["key"])
            cases.append(WorstCase(name, position, float(values[position]),
                                   margin(float(values[position]), figure.bound if figure is not None else None),
                                   verdicts[position] is True, rank == 0,
                                   out / WORST_FOLDER / f"{name}-{key[:KEY_DIGITS]}.toml",
                                   str(results.rows[position].get("controller", "design"))))
    return cases


def command(case: WorstCase) -> str:
    """The one command that reproduces a worst case."""
    words = f"ladder run --scenario {case.scenario_file}"
    return words if case.controller == "design" else f"{words} --controller {case.controller}"


def _inputs_text(results: Results, position: int) -> str:
    """The row's inputs that vary over the campaign (the others are the same in every row)."""
    row = results.rows[position]
    varying = [name for name in results.inputs if len({other[name] for other in results.rows}) > 1] or results.inputs
    return " ".join(f"{name}={row[name]:g}" if isinstance(row[name], float) else f"{name}={row[name]}"
                    for name in varying)


def _case_text(results: Results, case: WorstCase, catalogue: Mapping[str, Figure]) -> str:
    figure = catalogue.get(case.figure_id)
    spare = "-" if math.isnan(case.margin) else f"{case.margin:+.0%}"
    what = "worst" if case.worst else "failing"
    return (f"{case.figure_id} ({what}, {'pass' if case.passed else 'FAIL'}): {_format(case.value, figure)} "
            f"(bound {_shown(figure)}, margin {spare}), run {results.rows[case.position]['index']} "
            f"key {str(results.rows[case.position]['key'])[:KEY_DIGITS]}\n"
            f"  inputs: {_inputs_text(results, case.position)}\n"
            f"  {command(case)}")


def _stats_text(stats: Sequence[FigureStats], catalogue: Mapping[str, Figure]) -> str:
    header = ("figure", "bound", "min", "median", "max", "runs", "pass", "fail", "n/a")
    lines = [header] + [
        (item.figure_id, item.bound, *(_format(value, catalogue.get(item.figure_id))
                                       for value in (item.low, item.median, item.high)),
         str(item.measured), str(item.passed), str(item.failed), str(item.undefined)) for item in stats]
    widths = [max(len(line[column]) for line in lines) for column in range(len(header))]
    return "\n".join("  ".join(cell.ljust(width) if column < 2 else cell.rjust(width)
                               for column, (cell, width) in enumerate(zip(line, widths))).rstrip() for line in lines)


def _counts_text(name: str, total: Counts) -> str:
    return f"campaign {name}: {total.runs} runs, {total.passed} passed, {total.failed} failed, {total.undefined} n/a"


def summary_text(name: str, results: Results, catalogue: Mapping[str, Figure], cases: Sequence[WorstCase]) -> str:
    """The short summary: the counts, then each bounded figure's worst run and its command."""
    lines = [_counts_text(name, counts(results))]
    for case in cases:
        if case.worst:
            figure = catalogue.get(case.figure_id)
            spare = "-" if math.isnan(case.margin) else f"{case.margin:+.0%}"
            lines.append(f"  worst {case.figure_id}: {_format(case.value, figure)} (bound {_shown(figure)}, "
                         f"margin {spare}, {'pass' if case.passed else 'FAIL'}) at {_inputs_text(results, case.position)}"
                         f"\n    {command(case)}")
    return "\n".join(lines) + "\n"


def markdown_tables(name: str, results: Results, catalogue: Mapping[str, Figure]) -> str:
    """Markdown for docs/controller.md: the counts, every bounded figure's statistics, and per
    uncertainty label the runs passed and each bounded figure's worst value."""
    total = counts(results)
    lines = [f"Campaign `{name}`: {total.runs} runs, {total.passed} passed, {total.failed} failed, "
             f"{total.undefined} n/a.", "",
             "| figure | bound | min | median | max | pass | fail | n/a |", "|---|---|---:|---:|---:|---:|---:|---:|"]
    for item in figure_stats(results, catalogue):
        if item.figure_id in results.bounded:
            low, median, high = (_format(value, catalogue.get(item.figure_id))
                                 for value in (item.low, item.median, item.high))
            lines.append(f"| `{item.figure_id}` | {item.bound} | {low} | {median} | {high} | {item.passed} | "
                         f"{item.failed} | {item.undefined} |")
    lines += ["", "| uncertainty | runs | pass | fail | " + " | ".join(f"worst `{name}`" for name in results.bounded)
              + " |", "|---|---:|---:|---:|" + "---:|" * len(results.bounded)]
    labels = [str(row["uncertainty"]) for row in results.rows]
    for label in results.uncertainties():
        mine = [position for position, other in enumerate(labels) if other == label]
        overall = [results.verdicts["pass"][position] for position in mine]
        worst = []
        for figure_id in results.bounded:
            figure = catalogue.get(figure_id)
            judged = [position for position in mine if results.verdicts[figure_id][position] is not None]
            spare = [(margin(float(results.values[figure_id][position]), figure.bound if figure else None), position)
                     for position in judged]
            finite = [item for item in spare if not math.isnan(item[0])]
            worst.append(_format(float(results.values[figure_id][min(finite)[1]]), figure) if finite else "n/a")
        lines.append(f"| {label} | {len(mine)} | {overall.count(True)} | {overall.count(False)} | "
                     + " | ".join(worst) + " |")
    return "\n".join(lines) + "\n"


def _axis_cells(values: np.ndarray) -> tuple[np.ndarray, list[str]]:
    """Each value's cell on a pass map's axis and the cells' labels: one cell a distinct value,
    or :data:`MAX_MAP_CELLS` equal bins when there are more distinct values than that."""
    distinct = np.unique(values)
    if distinct.size <= MAX_MAP_CELLS:
        return np.searchsorted(distinct, values), [f"{value:g}" for value in distinct]
    edges = np.linspace(distinct[0], distinct[-1], MAX_MAP_CELLS + 1)
    cells = np.clip(np.searchsorted(edges, values, side="right") - 1, 0, MAX_MAP_CELLS - 1)
    return cells, [f"{low:.3g}-{high:.3g}" for low, high in zip(edges[:-1], edges[1:])]


@dataclass(frozen=True)
class PassMap:
    """The pass map of one uncertainty label: per (payload cell, length cell) the share of its
    judged runs passing (NaN: no judged run) and the count failing; the cells' labels."""

    label: str
    share: np.ndarray
    failing: np.ndarray
    length_cells: list[str]
    payload_cells: list[str]


def pass_maps(results: Results) -> list[PassMap]:
    """One map per uncertainty label (in the order of their first run; beyond
    :data:`MAX_MAP_PANELS` labels the rest share the last map) over the same cells: the runs
    of the other axes (lever, seed, ...) aggregated into their (length, load) cell."""
    columns, length_cells = _axis_cells(np.array([float(row["length_m"]) for row in results.rows]))
    rows, payload_cells = _axis_cells(np.array([float(row["payload_kg"]) for row in results.rows]))
    labels = [str(row["uncertainty"]) for row in results.rows]
    panels = results.uncertainties()
    if len(panels) > MAX_MAP_PANELS:  # the rest share the last panel
        rest = f"{len(panels) - MAX_MAP_PANELS + 1} other uncertainties"
        kept = set(panels[:MAX_MAP_PANELS - 1])
        labels = [label if label in kept else rest for label in labels]
        panels = [*panels[:MAX_MAP_PANELS - 1], rest]
    maps = []
    for label in panels:
        passed = np.zeros((len(payload_cells), len(length_cells)), dtype=int)
        failing = np.zeros_like(passed)
        for position, verdict in enumerate(results.verdicts["pass"]):
            if labels[position] == label and verdict is not None:
                (passed if verdict else failing)[rows[position], columns[position]] += 1
        judged = passed + failing
        share = np.divide(passed, judged, out=np.full(passed.shape, np.nan), where=judged > 0)
        maps.append(PassMap(label, share, failing, length_cells, payload_cells))
    return maps


def pass_maps_png(maps: Sequence[PassMap]) -> bytes:
    """The maps as small multiples: length (m) across, payload (kg) up; a cell's colour is the
    share of its judged runs passing, its text the failing count (none: no judged run)."""
    across = min(3, len(maps))
    down = math.ceil(len(maps) / across)
    height = len(maps[0].payload_cells)
    figure, axes = plt.subplots(down, across, figsize=(4.2 * across + 1.0, (0.45 * height + 1.6) * down),
                                squeeze=False, layout="constrained")
    images = []
    for axis, item in zip(axes.flat, maps):
        images.append(axis.imshow(item.share, origin="lower", aspect="auto", cmap="RdYlGn", vmin=0.0, vmax=1.0))
        for (row, column), share in np.ndenumerate(item.share):
            if not math.isnan(share):
                axis.text(column, row, str(item.failing[row, column]), ha="center", va="center", fontsize=8,
                          color="black" if share > 0.3 else "white")
        axis.set_title(item.label, fontsize=10)
        axis.set_xticks(range(len(item.length_cells)), item.length_cells,
                        rotation=90 if len(item.length_cells) > 6 else 0, fontsize=8)
        axis.set_yticks(range(height), item.payload_cells, fontsize=8)
        axis.set_xlabel("length $L$ (m)")
        axis.set_ylabel("payload (kg)")
    for axis in list(axes.flat)[len(maps):]:
        axis.set_visible(False)
    figure.colorbar(images[0], ax=axes, shrink=0.8, label="share of runs passing")
    figure.suptitle("Pass maps: share of runs meeting every defined bound (the number: runs failing)")
    return png_bytes(figure)


def histograms_png(results: Results, catalogue: Mapping[str, Figure]) -> bytes:
    """One panel per bounded figure: its values where the bound is defined and where not
    (stacked), the bound as a dashed line (ratios in %)."""
    names = list(results.bounded)
    if not names:  # no run measured a bounded figure (every run failed to run)
        figure, axis = plt.subplots(figsize=(5.0, 1.5), layout="constrained")
        axis.text(0.5, 0.5, "no run measured a bounded figure", ha="center", va="center")
        axis.set_axis_off()
        return png_bytes(figure)
    across = min(2, len(names))
    down = math.ceil(len(names) / across)
    figure, axes = plt.subplots(down, across, figsize=(5.0 * across, 2.8 * down), squeeze=False, layout="constrained")
    for axis, name in zip(axes.flat, names):
        info = catalogue.get(name)
        scale, unit = (100.0, "%") if info is not None and info.unit == "" else (1.0, info.unit if info else "")
        values = results.values[name] * scale
        verdicts = results.verdicts[name]
        judged = [value for value, verdict in zip(values, verdicts) if verdict is not None and math.isfinite(value)]
        other = [value for value, verdict in zip(values, verdicts) if verdict is None and math.isfinite(value)]
        bound = info.bound if info is not None else None
        limit = [bound.limit * scale] if bound is not None and math.isfinite(bound.limit) else []
        if judged or other:  # one set of bins over the values and the bound
            span = [*judged, *other, *limit]
            axis.hist([judged, other], bins=np.linspace(min(span), max(span), HISTOGRAM_BINS + 1) if max(span) > min(span)
                      else HISTOGRAM_BINS, stacked=True, color=["tab:blue", "lightgrey"],
                      label=["bound defined", "n/a (bound not defined)"])
        for value in limit:
            axis.axvline(value, color="tab:red", linestyle="--", label=f"bound {_shown(info)}")
        axis.set_title(name, fontsize=10)
        axis.set_xlabel(f"{info.label if info else name} ({unit})" if unit else (info.label if info else name),
                        fontsize=8)
        axis.set_ylabel("runs")
        axis.grid(True, alpha=GRID_ALPHA)
        if axis.get_legend_handles_labels()[0]:
            axis.legend(fontsize=7)
    for axis in list(axes.flat)[len(names):]:
        axis.set_visible(False)
    figure.suptitle("Histograms of the bounded figures")
    return png_bytes(figure)


def _scenario_of_default() -> Callable[[Run], Scenario]:
    from tools.campaign.evaluate import scenario_of

    return scenario_of


def write_report(results: Path, out: Path, *, scenario_of: Callable[[Run], Scenario] | None = None,
                 name: str | None = None) -> list[Path]:
    """Write the report of the campaign results ``results`` into the folder ``out``:
    report.html (self-contained), pass_maps.png, histograms.png, summary.txt, figures.md and
    worst/<figure>-<key>.toml (the worst cases' scenarios, via ``scenario_of``; default
    tools.campaign.evaluate.scenario_of). ``name``: the campaign's (default: the results'
    folder name without ``campaign-``). Returns the paths written. UserError for results
    that are missing, empty or not a campaign's."""
    from tools.core.scenario_file import scenario_text
    from tools.trace.html import Section, render_html

    loaded = load_results(results)
    name = name if name is not None else results.resolve().parent.name.removeprefix("campaign-")
    catalogue = figure_catalogue()
    cases = worst_cases(loaded, catalogue, out)
    to_scenario = scenario_of if scenario_of is not None else _scenario_of_default()
    scenarios = {case.scenario_file: scenario_text(to_scenario(loaded.run(case.position)),
                                                   f"{name} {case.figure_id} run {loaded.rows[case.position]['index']}")
                 for case in cases}
    maps, histograms = pass_maps_png(pass_maps(loaded)), histograms_png(loaded, catalogue)
    summary = summary_text(name, loaded, catalogue, cases)
    stats = figure_stats(loaded, catalogue)
    provenance = "\n".join(f"{key}: {', '.join(values)}" for key, values in loaded.provenance.items())
    page = render_html(f"Campaign {name}", [
        Section("Counts", f"{_counts_text(name, counts(loaded))}\nresults: {results}\n"
                          f"inputs: {', '.join(loaded.inputs)}\n{provenance}".rstrip()),
        Section("Figures over the campaign", _stats_text(stats, catalogue)),
        Section("Pass maps over length and load", "", [("share of runs passing per (length, load), one panel "
                                                        "per uncertainty; the cell's number: failing runs", maps)]),
        Section("Histograms of the bounded figures", "", [("each bounded figure over the runs, its bound dashed",
                                                           histograms)]),
        Section("Worst cases (each reproduced by its command)",
                "\n\n".join(_case_text(loaded, case, catalogue) for case in cases) or "no bounded figure"),
    ])
    files: dict[Path, str | bytes] = {out / PAGE_NAME: page, out / MAPS_NAME: maps, out / HISTOGRAMS_NAME: histograms,
                                      out / SUMMARY_NAME: summary,
                                      out / MARKDOWN_NAME: markdown_tables(name, loaded, catalogue)}
    with staged_folder(out / WORST_FOLDER) as staging:
        write_files({staging / path.name: text for path, text in scenarios.items()})
    write_files(files)
    return [*scenarios, *files]
