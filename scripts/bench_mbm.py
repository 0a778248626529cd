"""`python scripts/bench_mbm.py ...` = `cellplan bench-mbm ...` (cellplan.commands.bench_mbm)."""
from cellplan.cli import run
raise SystemExit(run("bench_mbm", program="bench_mbm.py"))
