"""`python scripts/bench_training.py ...` = `cellplan bench-training ...` (cellplan.commands.bench_training)."""
from cellplan.cli import run
raise SystemExit(run("bench_training", program="bench_training.py"))
