"""Tools built on the warpsph core: the paper's baffle study (``study``, ``study_report``), the
speed-against-accuracy chart and the stability map (``charts/``), the linear sloshing theory they check
against (``linear_sloshing``) and the Dask sweeps that run their cases (``sweeps``). They import the core;
the core never imports them. Installed with the ``studies`` extra's dependencies (Dask, matplotlib).
"""
