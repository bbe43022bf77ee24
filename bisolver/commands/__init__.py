"""Subcommands of the ``bisolver`` command (one module each: add_arguments, run)."""
