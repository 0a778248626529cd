"""`python scripts/check_agreement.py ...` = `cellplan check-agreement ...` (cellplan.commands.check_agreement)."""
from cellplan.cli import run
raise SystemExit(run("check-agreement", program="check_agreement.py"))
