"""`ladder run`: the paper's experiments without a bus, then the controlled move over it.

- :mod:`tools.run.cli`: the verb (options, progress, the staged output folder);
- :mod:`tools.run.experiments`: each experiment as a function returning its figures
  (shared with the acceptance tests);
- :mod:`tools.run.acceptance`: the figures of a run and their bounds, with where each
  is defined; :mod:`tools.run.table`: bounds, domains, judging, the printed table;
- :mod:`tools.run.metrics_file`: metrics.json (schema, figures by id, provenance);
- :mod:`tools.run.plots`: their PNG plots (the layouts in :mod:`tools.figures`);
  :mod:`tools.run.page`: report.html, the run's single-file page.
"""
