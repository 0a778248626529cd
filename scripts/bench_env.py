"""`python scripts/bench_env.py ...` = `cellplan bench-env ...` (cellplan.commands.bench_env)."""
from cellplan.cli import run
raise SystemExit(run("bench_env", program="bench_env.py"))
