"""One module per ``cellplan`` subcommand (module ``make_problems`` is ``cellplan make-problems``), each
with ``main(argv: list[str] | None) -> int`` (the exit status); ``cellplan.cli`` lists them."""
