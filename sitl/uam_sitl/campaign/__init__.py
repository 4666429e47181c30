"""Campaigns: randomized Monte-Carlo sweeps of missions (``uam-campaign``, docs/campaigns.md).

* :mod:`.spec` loads and validates a campaign file; :mod:`.distributions` its values;
  :mod:`.generators` the derived generators (surface, path, wind, ...);
* :mod:`.scenario` builds each run's documents (pure, deterministic);
* :mod:`.worker` flies one run; :mod:`.executors` spreads runs over a local process pool
  or a Dask cluster; :mod:`.store` keeps the rows on disk;
* :mod:`.summary` (reading :mod:`.rows`, judging :mod:`.criteria`, writing
  :mod:`.summary_markdown`) and :mod:`.campaign_figures` report; :mod:`.driver` ties them together.
"""
