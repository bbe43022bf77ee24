"""Subcommands of the ``stokestrap`` command (one module each: add_arguments, run)."""
