"""`python scripts/make_problems.py ...` = `cellplan make-problems ...` (cellplan.commands.make_problems)."""
from cellplan.cli import run
raise SystemExit(run("make_problems", program="make_problems.py"))
