"""`python scripts/bench_ik.py ...` = `cellplan bench-ik ...` (cellplan.commands.bench_ik)."""
from cellplan.cli import run
raise SystemExit(run("bench_ik", program="bench_ik.py"))
