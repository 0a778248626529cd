"""`python scripts/survey_placements.py ...` = `cellplan survey-placements ...` (cellplan.commands.survey_placements)."""
from cellplan.cli import run
raise SystemExit(run("survey_placements", program="survey_placements.py"))
