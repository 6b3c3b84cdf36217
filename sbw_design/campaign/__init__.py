"""Monte Carlo verification campaigns over a grid of plants, controllers, faults and periods.

``sbw-design campaign SPEC.toml -o DIR`` (docs/campaign.md): :mod:`.spec` reads the TOML spec,
:mod:`.case` turns it into cases (one grid point × one seed, a pure function of its
definition, named by a stable ``case_id``), :mod:`.designs` designs and verifies the gains
once per (plant, T, theorem), :mod:`.runner` runs one case (Python reference or compiled C
kernel), :mod:`.execute` scatters them over a Dask cluster, :mod:`.store` keeps the results
as an append-only Parquet dataset, :mod:`.summary` writes ``summary.md``/``summary.html`` and
:mod:`.replay` re-runs one case for ``sbw-design simulate --case DIR CASE_ID``.
"""
