"""`python scripts/profile_plan.py ...` = `cellplan profile-plan ...` (cellplan.commands.profile_plan)."""
from cellplan.cli import run
raise SystemExit(run("profile_plan", program="profile_plan.py"))
