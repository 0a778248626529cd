"""`python scripts/plan.py ...` = `cellplan plan ...` (cellplan.commands.plan)."""
from cellplan.cli import run
raise SystemExit(run("plan", program="plan.py"))
