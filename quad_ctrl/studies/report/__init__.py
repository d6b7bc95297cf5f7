"""``quad-ctrl report``: scenarios x vehicles x controllers into one report a paper can cite.

=================================================  ==============================================
:mod:`~quad_ctrl.studies.report.schema`            the suite file, its loading and cells
:mod:`~quad_ctrl.studies.report.execute`           a group's runs and margins into a run folder
:mod:`~quad_ctrl.studies.report.tables`            one row per cell, sweep success intervals
:mod:`~quad_ctrl.studies.report.render`            report.md and the self-contained report.html
:mod:`~quad_ctrl.studies.report.api`               :func:`report`: the whole folder
=================================================  ==============================================
"""

from quad_ctrl.studies.report.api import OUTPUTS, ReportResult, report
from quad_ctrl.studies.report.schema import Suite, SuiteFile, load_suite

__all__ = ["OUTPUTS", "ReportResult", "Suite", "SuiteFile", "load_suite", "report"]
