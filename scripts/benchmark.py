"""`python scripts/benchmark.py ...` = `cellplan benchmark ...` (cellplan.commands.benchmark)."""
from cellplan.cli import run
raise SystemExit(run("benchmark", program="benchmark.py"))
