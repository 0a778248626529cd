"""`python scripts/bench_world.py ...` = `cellplan bench-world ...` (cellplan.commands.bench_world)."""
from cellplan.cli import run
raise SystemExit(run("bench_world", program="bench_world.py"))
