"""The report and the commands' outputs.

``rrps reproduce`` (:mod:`~rrps.report.run`) runs the paper's Section 5 cases
(:mod:`~rrps.report.reproduction` computes them as typed results) and writes figures, the
data behind them (CSV), ``summary.json`` and ``index.html``
(:mod:`~rrps.report.html`), with every number the paper states beside rrps' value and its
verdict (:mod:`~rrps.report.rows`), the paper's figures one by one
(:mod:`~rrps.report.sections`) and the results cache (:mod:`~rrps.report.cache`). The
other commands' files: :mod:`~rrps.report.writers`; a sweep's folder:
:mod:`~rrps.report.sweep`.
"""

from __future__ import annotations

from rrps.report.rows import FINDINGS, statement_summary, success_text, summary_lines
from rrps.report.run import Reproduced, report_formats, reproduce
from rrps.report.writers import (
    mujoco_check,
    verify_report,
    write_maps,
    write_model_map,
    write_plan,
    write_study,
)

__all__ = [
    "FINDINGS",
    "Reproduced",
    "mujoco_check",
    "report_formats",
    "reproduce",
    "statement_summary",
    "success_text",
    "summary_lines",
    "verify_report",
    "write_maps",
    "write_model_map",
    "write_plan",
    "write_study",
]
