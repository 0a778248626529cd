"""``python -m cellplan ...`` is ``cellplan ...``."""

from cellplan.cli import main

raise SystemExit(main())
