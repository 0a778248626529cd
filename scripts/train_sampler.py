"""`python scripts/train_sampler.py ...` = `cellplan train-sampler ...` (cellplan.commands.train_sampler)."""
from cellplan.cli import run
raise SystemExit(run("train_sampler", program="train_sampler.py"))
