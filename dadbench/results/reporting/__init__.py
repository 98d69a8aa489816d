"""Reporting: what reads run records (and the registries) and shows them to a reader.

The leaderboard's rows (``leaderboard``: records to ranked rows; ``rows``: the typed
:class:`~dadbench.results.reporting.rows.Row`; ``ranking``, ``stats``, ``paper``), its
sections as blocks (``doc``, ``board``, ``headline``, ``table2``, ``control_board``), its
files (``report``: Markdown, CSV and a run's summary; ``html``: the page), its figures
(``plotting``, ``figures``, ``video_figures``), one record in a terminal (``show``) and
the listing of ``dadbench list`` (``catalogue``, ``catalogue_build``). Nothing here runs
an experiment: it imports :mod:`dadbench.results.records` and
:mod:`dadbench.results.grids`, never :mod:`dadbench.results.running`.
"""
