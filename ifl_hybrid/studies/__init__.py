"""Studies: the paper's experiments and the hybrid extension, one folder each under ``studies/``.

``load_study(folder, profile)`` reads STUDY/study.toml (``spec.py``), ``run_study`` runs every
variant x seed and resumes (``execute.py``), ``build_report`` writes the tables, box plots,
ANOVA, claims and report.md from the saved runs (``report.py``). Command: ``ifl-hybrid study``.
"""

from ifl_hybrid.studies.execute import load_results, run_study
from ifl_hybrid.studies.report import build_report
from ifl_hybrid.studies.spec import Study, Variant, load_study

__all__ = ["Study", "Variant", "build_report", "load_results", "load_study", "run_study"]
