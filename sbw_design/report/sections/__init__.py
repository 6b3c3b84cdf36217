"""The report's sections: one module each, with its compute part(s) (plain data) and its
render function (data -> blocks). :mod:`sbw_design.report.registry` lists them in the
report's order."""

from sbw_design.report.sections.errata import assumption_tables

__all__ = ["assumption_tables"]
