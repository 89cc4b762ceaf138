"""`ladder run`: the paper's experiments without a bus, then the controlled move over it.

- :mod:`tools.run.cli`: the verb (options, the table of figures, metrics.json, the
  staged output folder);
- :mod:`tools.run.experiments`: each experiment as a function returning its figures
  (shared with the acceptance tests);
- :mod:`tools.run.plots`: their PNG plots (the layouts in :mod:`tools.figures`).
"""
