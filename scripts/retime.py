"""`python scripts/retime.py ...` = `cellplan retime ...` (cellplan.commands.retime)."""
from cellplan.cli import run
raise SystemExit(run("retime", program="retime.py"))
