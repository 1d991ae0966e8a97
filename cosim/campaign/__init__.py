"""Monte-Carlo campaigns of Tables 3-5 on a distributed (dask) engine.

* :mod:`cosim.campaign.runner`: the per-worker :class:`~cosim.campaign.runner.Runner`
  protocol, the registry ``RUNNERS`` and the monolithic reference ``TruthRunner``;
* :mod:`cosim.campaign.store`: the SQLite (WAL) results store, one committed row per sample;
* :mod:`cosim.campaign.engine`: dask.distributed execution, retries, resume, progress;
* :mod:`cosim.campaign.report`: Markdown report with PNG figures (tables and single runs).

See ``docs/campaigns.md``.
"""
