"""`python scripts/check_agreement.py ...` = `cellplan check-agreement ...` (cellplan.commands.check_agreement)."""
from cellplan.cli import run
raise SystemExit(run("check_agreement", program="check_agreement.py"))
