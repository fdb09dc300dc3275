"""``initiative reproduce``: every experiment of the paper that can run here, in one resumable command.

All closed-loop runs are cells of one pool (``OUT/cells``, see :mod:`..sweep`), run in parallel
and resumable; the report is assembled from the cells, so a rerun after an interruption only
computes what is missing. Methods or users that this installation lacks (or that need an LLM
endpoint that is not configured) are listed in the report as not run, never silently dropped.

The parts (docs/layers.md): :mod:`.plan` (options, constants, the :class:`Plan` of cells), :mod:`.run`
(running or reusing the cells and the offline evaluations, then assembling), :mod:`.sections` and
:mod:`.paper_sections` (one function per report section, net and paper protocol), :mod:`.write`
(the header, report.md, results.json, results.csv) and :mod:`.common` (helpers the sections share).
"""

from __future__ import annotations

from .common import _fmt, _last_days_summary, _pm, _public_row, _row
from .paper_sections import NET_PARAGRAPH, PROTOCOLS_PARAGRAPH, _assemble_paper, _paper_differences
from .plan import (
    C_THRESH_GRID,
    DEFAULT_SEEDS,
    METHOD_NAMES,
    NET,
    OFFLINE_METHODS,
    PAPER,
    PAPER_ABLATIONS,
    PAPER_C_THRESH_GRID,
    PAPER_CORE_SCRIPTED,
    PAPER_METHODS,
    STREAK_SAFEGUARDS,
    TABLE2_METHODS,
    Plan,
    ReproduceOptions,
    reproduce_seeds,
)
from .run import cell_label, reproduce, write_fingerprints
from .sections import _assemble, _base_report, _miss_section
from .write import _write_report

__all__ = ["C_THRESH_GRID", "DEFAULT_SEEDS", "METHOD_NAMES", "NET", "NET_PARAGRAPH", "OFFLINE_METHODS", "PAPER",
           "PAPER_ABLATIONS", "PAPER_C_THRESH_GRID", "PAPER_CORE_SCRIPTED", "PAPER_METHODS", "PROTOCOLS_PARAGRAPH",
           "STREAK_SAFEGUARDS", "TABLE2_METHODS", "Plan", "ReproduceOptions", "cell_label", "reproduce",
           "reproduce_seeds", "write_fingerprints"]
# the private names above are re-exported for the tests and scripts that imported them from the old module
_PRIVATE = (_fmt, _last_days_summary, _pm, _public_row, _row, _assemble_paper, _paper_differences, _assemble,
            _base_report, _miss_section, _write_report)
