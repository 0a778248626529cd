"""`python scripts/train_retrieval.py ...` = `cellplan train-retrieval ...` (cellplan.commands.train_retrieval)."""
from cellplan.cli import run
raise SystemExit(run("train_retrieval", program="train_retrieval.py"))
