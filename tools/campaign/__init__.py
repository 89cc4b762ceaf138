"""``ladder campaign SPEC.toml``: grids and Monte Carlo over the workspace, its uncertainty and its
faults, run on dask.distributed, one Parquet row a run (docs/campaign.md).

- :mod:`tools.campaign.runs`: a campaign and its runs (identity, key, seed);
- :mod:`tools.campaign.spec`: the campaign file (TOML) and its expansion into runs;
- :mod:`tools.campaign.evaluate`: one run -> one row (the figures of ``ladder run``);
- :mod:`tools.campaign.store`, :mod:`tools.campaign.engine`: the resumable Parquet store and the
  dask execution;
- :mod:`tools.campaign.report`: the HTML and PNG report;
- :mod:`tools.campaign.cli`: the verb.
"""
