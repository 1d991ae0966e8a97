"""Subcommands of ``zpm`` (see :mod:`cosim.cli`)."""
