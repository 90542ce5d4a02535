"""Subcommands of the ``precise-insert`` CLI (one module each)."""
