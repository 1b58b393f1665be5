"""`fo-control` subcommands of the bag subpackage."""


def register(sub):
    """Add this subpackage's subcommands to the fo-control parser."""
