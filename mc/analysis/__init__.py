"""Analysis of datasets: statistics, sensitivity indices, envelope maths, the budget table, the thesis's tables.

Everything here reads datasets (through :mod:`mc.dataset`) and returns numbers and pandas
tables, for the report and notebooks alike.  It draws nothing (no matplotlib) and flies nothing.
"""
