"""`python scripts/export.py ...` = `cellplan export ...` (cellplan.commands.export)."""
from cellplan.cli import run
raise SystemExit(run("export", program="export.py"))
