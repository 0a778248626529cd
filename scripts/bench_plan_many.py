"""`python scripts/bench_plan_many.py ...` = `cellplan bench-plan-many ...` (cellplan.commands.bench_plan_many)."""
from cellplan.cli import run
raise SystemExit(run("bench_plan_many", program="bench_plan_many.py"))
