"""`python scripts/compare.py ...` = `cellplan compare ...` (cellplan.commands.compare)."""
from cellplan.cli import run
raise SystemExit(run("compare", program="compare.py"))
