"""`python scripts/search_contract.py ...` = `cellplan search-contract ...` (cellplan.commands.search_contract)."""
from cellplan.cli import run
raise SystemExit(run("search_contract", program="search_contract.py"))
