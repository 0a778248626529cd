"""The ``cellplan`` command: one entry point (``[project.scripts]`` in pyproject.toml) with a
subcommand per job, ``cellplan plan``, ``cellplan retime``, ``cellplan demo``, ... (``cellplan --help``
lists them). The top of the import graph: it may import every package, and nothing imports it.

* ``cellplan.cli``: the dispatch (``main``), and ``run(name)`` for the thin ``scripts/*.py`` wrappers;
  Ctrl-C and SIGTERM end every command the same way (one line; 130 and 143).
* ``cellplan.common``: the helpers the commands share (``UserError``, ``fail``, ``Parser``,
  ``check_out_file``/``check_out_dir``, ``write_json`` without bare NaN, ``progress_line``).
* ``cellplan.commands.<name>``: one module per command, each with ``main(argv) -> int``.
"""
