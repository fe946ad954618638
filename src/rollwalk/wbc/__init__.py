"""rollwalk.wbc."""
