"""`python scripts/make_dataset.py ...` = `cellplan make-dataset ...` (cellplan.commands.make_dataset)."""
from cellplan.cli import run
raise SystemExit(run("make_dataset", program="make_dataset.py"))
