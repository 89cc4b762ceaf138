"""The single-file HTML page of one ``ladder run`` (report.html): the table of figures and
their bounds, every plot of the run, then the trace report of its run over the CAN bus
(tools/trace's sections and figures). Rendered by :func:`tools.trace.html.render_html`:
PNGs inline as data: URIs, no external reference."""
from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

from tools.trace.html import Section, render_html
from tools.trace.outputs import ReportOutput, report_sections

#: the caption of each plot of ``ladder run``, by file name
CAPTIONS = {
    "fig7_cage_angle.png": "Cage angle against the flat output's reference, with the error (cf. paper Fig. 7)",
    "fig8_tip_deflection.png": "Tip deflection v uncontrolled, feedforward only and controlled (cf. paper Fig. 8)",
    "fig6_observer.png": "Fundamental sway: strain gauge, observer estimate and the true v0 (cf. paper Fig. 6)",
    "fig2_spectrum.png": "Valve step response: spectra of the tip gyro and the strain gauge (cf. paper Fig. 2)",
}


def run_page(title: str, table: str, plots: Mapping[Path, bytes], trace_report: ReportOutput) -> str:
    """The page: ``table`` (the printed banner and table) with the run's ``plots`` (path ->
    PNG, captioned by file name), then the trace report's sections."""
    figures = [(CAPTIONS.get(path.name, path.name), png) for path, png in plots.items()]
    return render_html(title, [Section("Figures and acceptance bounds", table, figures),
                               *report_sections(trace_report, prefix="Run over the CAN bus: trace report, ")])
