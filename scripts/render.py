"""`python scripts/render.py ...` = `cellplan render ...` (cellplan.commands.render)."""
from cellplan.cli import run
raise SystemExit(run("render", program="render.py"))
