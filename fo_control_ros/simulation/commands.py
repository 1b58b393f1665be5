"""`fo-control` subcommands of the simulation subpackage."""


def register(sub):
    """Add this subpackage's subcommands to the fo-control parser."""
