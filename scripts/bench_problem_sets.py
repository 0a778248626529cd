"""`python scripts/bench_problem_sets.py ...` = `cellplan bench-problem-sets ...` (cellplan.commands.bench_problem_sets)."""
from cellplan.cli import run
raise SystemExit(run("bench_problem_sets", program="bench_problem_sets.py"))
