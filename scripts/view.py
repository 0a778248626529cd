"""`python scripts/view.py ...` = `cellplan view ...` (cellplan.commands.view)."""
from cellplan.cli import run
raise SystemExit(run("view", program="view.py"))
