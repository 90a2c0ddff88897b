"""What the thesis reports for its 500-run Monte Carlo (Section 4.2.2), as data.

Used by the report and the notebook to put this campaign's results beside the
thesis's.  The values are transcribed from the thesis; nothing here is
computed.

* :data:`TABLE_4_11` -- the input x output correlation matrix (thesis Table
  4.11; the thesis does not say whether it is Pearson or Spearman -- the
  comparison uses Pearson).
* :data:`FIG_4_15_RANGES` -- the ranges the thesis's text gives for the
  histograms of Fig 4.15 (time of flight and the five klm errors).

The thesis names the in-plane and out-of-plane position errors ``eps_l`` and
``eps_m``; this project calls them ``eps_rl`` and ``eps_rm``
(:data:`THESIS_OUTPUTS` maps one to the other).
"""
from __future__ import annotations

import re

import pandas as pd

#: thesis column label -> output name in this project (core/params.py OUTPUTS)
THESIS_OUTPUTS = {
    "time of flight": "time_of_flight",
    "eps_l": "eps_rl",
    "eps_m": "eps_rm",
    "eps_vk": "eps_vk",
    "eps_vl": "eps_vl",
    "eps_vm": "eps_vm",
}

#: thesis row label -> regular expression matched against a dataset's truth input column
THESIS_INPUTS = {
    "m0": r"^vehicle\.liftoff_mass_kg$",
    "Isp": r"^vehicle\.stage\[\d+\]\.isp_s$",
    "mdot": r"^vehicle\.stage\[\d+\]\.mass_flow_kg_s$",
    "x0": r"^release\.x_m$",
    "y0": r"^release\.altitude_m$",
    "z0": r"^release\.z_m$",
    "vx0": r"^release\.velocity_m_s\.x$",
    "vy0": r"^release\.velocity_m_s\.y$",
    "vz0": r"^release\.velocity_m_s\.z$",
}

_ROWS = ["m0", "Isp", "mdot", "x0", "y0", "z0", "vx0", "vy0", "vz0"]
_COLS = list(THESIS_OUTPUTS)
_VALUES = [
    [0.76, 0.52, 0.09, 0.64, -0.08, 0.09],
    [-0.20, -0.08, 0.05, -0.01, -0.03, 0.04],
    [0.04, 0.04, -0.03, 0.00, -0.03, -0.02],
    [-0.10, -0.05, 0.06, 0.02, -0.07, 0.06],
    [-0.01, 0.06, -0.05, 0.04, -0.05, -0.04],
    [0.13, 0.05, 0.03, 0.09, -0.06, 0.04],
    [-0.60, -0.20, 0.08, -0.02, 0.08, 0.08],
    [-0.02, -0.02, 0.05, 0.02, -0.04, 0.05],
    [0.01, -0.05, 0.05, 0.03, -0.01, -0.06],
]

#: thesis Table 4.11 (rows: dispersed inputs, columns: thesis output labels)
TABLE_4_11 = pd.DataFrame(_VALUES, index=pd.Index(_ROWS, name="input"), columns=pd.Index(_COLS, name="output"))

#: number of runs of the thesis campaign
THESIS_RUNS = 500

#: ranges read from the thesis text about Fig 4.15: output -> (low, high, unit)
FIG_4_15_RANGES = {
    "time_of_flight": (200.0, 203.0, "s"),
    "eps_rl": (-100.0, 100.0, "m"),
    "eps_rm": (-0.5, 0.5, "m"),
    "eps_vk": (-180.0, 20.0, "m/s"),
    "eps_vl": (-30.0, 140.0, "m/s"),
    "eps_vm": (-0.5, 0.5, "m/s"),
}


def table_4_11(project_names=True):
    """Table 4.11 as a DataFrame; with ``project_names`` the columns are this project's output names."""
    t = TABLE_4_11.copy()
    if project_names:
        t.columns = pd.Index([THESIS_OUTPUTS[c] for c in t.columns], name="output")
    return t


def match_inputs(columns):
    """Map thesis row labels to a dataset's input columns.

    Returns ``{label: column}`` for every label that matches exactly one
    truth column (``knowledge.*`` columns are never matched).  Where a label
    matches several columns (e.g. the Isp of each stage dispersed separately)
    the first is taken and the others are listed in ``ambiguous``.

    Returns
    -------
    (dict, dict)
        ``matched`` label -> column, ``ambiguous`` label -> list of the columns not used.
    """
    matched, ambiguous = {}, {}
    truth = [c for c in columns if not str(c).startswith("knowledge.")]
    for label, pattern in THESIS_INPUTS.items():
        hits = [c for c in truth if re.match(pattern, str(c))]
        if hits:
            matched[label] = hits[0]
            if len(hits) > 1:
                ambiguous[label] = hits[1:]
    return matched, ambiguous


def ranges_table():
    """The Fig 4.15 ranges as a DataFrame indexed by output (columns low, high, unit)."""
    return pd.DataFrame(
        [(k, lo, hi, u) for k, (lo, hi, u) in FIG_4_15_RANGES.items()],
        columns=["output", "thesis_low", "thesis_high", "unit"],
    ).set_index("output")
