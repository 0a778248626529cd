"""`python scripts/demo.py ...` = `cellplan demo ...` (cellplan.commands.demo)."""
from cellplan.cli import run
raise SystemExit(run("demo", program="demo.py"))
