"""mavlink subpackage."""
