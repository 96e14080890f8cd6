"""cavityrom.compare: the computed modes against the paper's Table 2 and the measured lines.

Beside the fem stage: it takes computed modes (``ModalResult.modes``), lists them as a 3-D code
would (each n >= 1 mode twice, rigid modes as zeros), assigns each of the paper's 24 ANSYS
entries a computed mode one-to-one (Hungarian algorithm on log-frequency), scores the computed
spectra of the four supports against the measured microphonic lines, and tabulates the
sensitivity of the first modes of each family to the unknowns of the paper's model.

Examples
--------
>>> from cavityrom.compare import PAPER_TABLE2_HZ, assign_one_to_one
>>> assign_one_to_one(PAPER_TABLE2_HZ["fixed-free"][:2], [8.7, 9.0, 50.0]).tolist()
[0, 1]
"""

from ..paper import (
    MEASURED_LINES_HZ,
    PAPER_CITATION,
    PAPER_COLUMN,
    PAPER_TABLE2_HZ,
    PaperEntry,
    paper_entries,
    table2_max_hz,
)
from .comparison import COMPARISON_SCHEMA, Table2Comparison, compare_table2, default_fmax_hz
from .figures import plot_lines, plot_table2
from .lines import LineMatch, LinesVerdict, SupportLineScore, line_score, lines_verdict, nearest_modes
from .listing import ListedMode, copies_3d, listing_3d
from .matching import UNMATCHED, Table2Row, assign_one_to_one, assignment_cost, match_table2
from .report import model_assumptions, summary_markdown, table2_markdown
from .sensitivity import (
    SENSITIVITY_PARAMETERS,
    SensitivityRow,
    first_of_each_family,
    perturbed_config,
    sensitivity_table,
    solve_config_modes,
)
from .spectrum import Table2Spectrum, table2_modes
from .stage import save_outputs, table2

__all__ = [
    "PAPER_CITATION", "PAPER_TABLE2_HZ", "PAPER_COLUMN", "MEASURED_LINES_HZ", "PaperEntry",
    "paper_entries", "table2_max_hz",
    "ListedMode", "listing_3d", "copies_3d",
    "UNMATCHED", "assign_one_to_one", "assignment_cost", "Table2Row", "match_table2",
    "LineMatch", "SupportLineScore", "LinesVerdict", "nearest_modes", "line_score", "lines_verdict",
    "SENSITIVITY_PARAMETERS", "SensitivityRow", "perturbed_config", "first_of_each_family",
    "sensitivity_table", "solve_config_modes",
    "Table2Comparison", "compare_table2", "default_fmax_hz", "COMPARISON_SCHEMA",
    "model_assumptions", "table2_markdown", "summary_markdown",
    "plot_table2", "plot_lines",
    "Table2Spectrum", "table2_modes", "table2", "save_outputs",
]
