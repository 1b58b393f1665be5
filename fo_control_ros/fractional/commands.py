"""`fo-control` subcommands of the fractional subpackage."""


def register(sub):
    """Add this subpackage's subcommands to the fo-control parser."""
