"""The thesis's reference data: printed gains, tables, settings, faults, errata, assumptions.

The data are TOML files in ``sbw_design/thesis/data/`` (package data, one file per kind, each
item once); :mod:`sbw_design.thesis.load` reads and validates them and holds the lookups;
:mod:`sbw_design.thesis.render` generates ``docs/errata.md`` and ``docs/assumptions.md``.
Nothing here is computed by the toolbox or claimed as reproduced.
"""
