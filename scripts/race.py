"""`python scripts/race.py ...` = `cellplan race ...` (cellplan.commands.race)."""
from cellplan.cli import run
raise SystemExit(run("race", program="race.py"))
