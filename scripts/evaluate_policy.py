"""`python scripts/evaluate_policy.py ...` = `cellplan evaluate-policy ...` (cellplan.commands.evaluate_policy)."""
from cellplan.cli import run
raise SystemExit(run("evaluate_policy", program="evaluate_policy.py"))
