"""Analysis of datasets: statistics, sensitivity indices, envelope maths, the error budget's table, the thesis's reference.

Everything here reads datasets (through :mod:`mc.dataset`) and returns numbers and pandas
tables, for the report and notebooks alike.  It draws nothing (no matplotlib) and flies nothing.
"""
