"""`python scripts/train_policy.py ...` = `cellplan train-policy ...` (cellplan.commands.train_policy)."""
from cellplan.cli import run
raise SystemExit(run("train_policy", program="train_policy.py"))
