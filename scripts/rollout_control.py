"""`python scripts/rollout_control.py ...` = `cellplan rollout-control ...` (cellplan.commands.rollout_control)."""
from cellplan.cli import run
raise SystemExit(run("rollout_control", program="rollout_control.py"))
