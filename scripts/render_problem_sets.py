"""`python scripts/render_problem_sets.py ...` = `cellplan render-problem-sets ...` (cellplan.commands.render_problem_sets)."""
from cellplan.cli import run
raise SystemExit(run("render_problem_sets", program="render_problem_sets.py"))
