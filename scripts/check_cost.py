"""`python scripts/check_cost.py ...` = `cellplan check-cost ...` (cellplan.commands.check_cost)."""
from cellplan.cli import run
raise SystemExit(run("check_cost", program="check_cost.py"))
