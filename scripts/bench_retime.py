"""`python scripts/bench_retime.py ...` = `cellplan bench-retime ...` (cellplan.commands.bench_retime)."""
from cellplan.cli import run
raise SystemExit(run("bench_retime", program="bench_retime.py"))
