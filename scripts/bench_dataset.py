"""`python scripts/bench_dataset.py ...` = `cellplan bench-dataset ...` (cellplan.commands.bench_dataset)."""
from cellplan.cli import run
raise SystemExit(run("bench_dataset", program="bench_dataset.py"))
