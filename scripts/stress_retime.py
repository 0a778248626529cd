"""`python scripts/stress_retime.py ...` = `cellplan stress-retime ...` (cellplan.commands.stress_retime)."""
from cellplan.cli import run
raise SystemExit(run("stress_retime", program="stress_retime.py"))
