"""`python scripts/compare_models.py ...` = `cellplan compare-models ...` (cellplan.commands.compare_models)."""
from cellplan.cli import run
raise SystemExit(run("compare_models", program="compare_models.py"))
