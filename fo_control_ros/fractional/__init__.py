"""fractional subpackage."""
