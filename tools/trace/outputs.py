"""Files of the trace commands, written all at once (``can_io.files.write_files``): every
output goes to a temporary file beside its target first and is renamed only when all
are complete.

:func:`trace_report` builds a report (bus statistics, optionally the control section
and its figures); :func:`report_files` lays it out as files; :func:`write_trace_report`
does both for ``ladder run`` (its own trace, everything on).
"""
from __future__ import annotations

import dataclasses
import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from can_io.files import check_output_location, write_files
from tools.trace.analyse import Progress, analyse_trace
from tools.trace.choices import SwaySource
from tools.trace.errors import TraceError
from tools.trace.report import control_json, control_text, report_json, report_text
from tools.trace.stream import ControlStream

if TYPE_CHECKING:
    from tools.trace.html import Section


def check_out_folder(folder: Path, option: str = "--out") -> None:
    """Refuse an --out that is not a folder that can be written (before any work)."""
    check_output_location(folder, option, folder=True)


@dataclass(frozen=True)
class ReportOutput:
    """A report (or comparison) ready to write: text, JSON document, figures (file suffix
    -> PNG) and the texts of the HTML sections (heading -> text)."""

    text: str
    document: dict[str, Any]
    figures: dict[str, bytes] = field(default_factory=dict)
    sections: dict[str, str] = field(default_factory=dict)


def trace_report(trace: str | os.PathLike[str], *, dbc: str | os.PathLike[str] | None = None,
                 channel: str | None = None, bitrate: int | None = None, control: bool | None = False,
                 figures: bool = False, sway_source: SwaySource = "auto",
                 progress: Progress | None = None, shown_as: str | None = None,
                 partial: bool = False) -> ReportOutput:
    """Bus statistics of ``trace`` and the control section (its signals kept in the same, single
    pass over the file) with ``control`` True, or with None (auto) where the trace has the signals it needs (else
    a note says why it is left out); with ``figures`` its PNG figures too. The report
    names the trace ``shown_as`` (default: its path as read); ``partial`` reads a truncated trace
    up to its last whole frame."""
    collector = ControlStream(sway_source, trace) if control is not False else None
    report = analyse_trace(trace, dbc, channel=channel, bitrate=bitrate, progress=progress, partial=partial,
                           also=collector)
    if shown_as is not None:
        report = dataclasses.replace(report, path=shown_as)
    bus_text, document = report_text(report), report_json(report)
    if collector is None:
        return ReportOutput(bus_text, document, sections={"Bus": bus_text})
    try:
        metrics = collector.report()
    except TraceError as error:
        if control:
            raise
        note = f"\ncontrol metrics: left out ({error.reason}); --control requires them\n"
        return ReportOutput(bus_text + note, document, sections={"Bus": bus_text + note})
    section = control_text(metrics)
    document["control"] = control_json(metrics)
    drawn: dict[str, bytes] = {}
    if figures:
        from tools.trace.plots import all_figures

        drawn = all_figures([(Path(trace).name, metrics)])
    return ReportOutput(bus_text + "\n" + section, document, drawn, {"Bus": bus_text, "Control": section})


def report_files(output: ReportOutput, title: str, stem: str, out: Path | None = None,
                 json_path: Path | None = None, html_path: Path | None = None) -> dict[Path, str | bytes]:
    """The files of a report: ``STEM.txt``, ``STEM.json`` and ``STEM.<figure>`` in ``out``; the
    JSON at ``json_path``; the single-file HTML page (headed ``title``) at ``html_path``."""
    encoded = json.dumps(output.document, indent=2) + "\n"
    files: dict[Path, str | bytes] = {}
    if out is not None:
        files[out / f"{stem}.txt"] = output.text
        files[out / f"{stem}.json"] = encoded
        files.update({out / f"{stem}.{suffix}": png for suffix, png in output.figures.items()})
    if json_path is not None:
        files[json_path] = encoded
    if html_path is not None:
        files[html_path] = report_html(title, output)
    return files


def trace_report_files(output: ReportOutput, trace: str | os.PathLike[str], out: Path | None = None,
                       json_path: Path | None = None, html_path: Path | None = None) -> dict[Path, str | bytes]:
    """:func:`report_files` of a trace report: ``TRACE-NAME.report.txt``, ``.report.json``, ``.report.<figure>``."""
    name = Path(trace).name
    return report_files(output, f"Trace report: {name}", f"{name}.report", out, json_path, html_path)


def report_html(title: str, output: ReportOutput) -> str:
    """The single-file HTML page of a report: :func:`report_sections`."""
    from tools.trace.html import render_html

    return render_html(title, report_sections(output))


def report_sections(output: ReportOutput, prefix: str = "") -> list[Section]:
    """The HTML sections of a report (headings after ``prefix``), the figures after the last one."""
    from tools.trace.html import Section
    from tools.trace.plots import FIGURES

    figures = [(FIGURES[suffix][0], png) for suffix, png in output.figures.items()]
    headings = list(output.sections)
    return [Section(prefix + heading, output.sections[heading], figures if heading == headings[-1] else ())
            for heading in headings]


def write_trace_report(trace_path: str | os.PathLike[str], out_dir: str | os.PathLike[str],
                       html: bool = True, shown_as: str | None = None) -> tuple[list[Path], ReportOutput]:
    """Write the full report of ``trace_path`` (bus and control sections, figures, and with
    ``html`` the single-file page) into ``out_dir``, naming the trace ``shown_as`` (default:
    ``trace_path``; ``ladder run`` names where its staged folder goes); returns the paths
    written and the report (``ladder run`` puts its sections on its own page)."""
    folder = Path(out_dir)
    check_out_folder(folder, "report folder")
    output = trace_report(trace_path, control=True, figures=True, shown_as=shown_as)
    html_path = folder / f"{Path(trace_path).name}.report.html" if html else None
    files = trace_report_files(output, trace_path, folder, html_path=html_path)
    write_files(files)
    return list(files), output
