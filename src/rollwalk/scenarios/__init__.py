"""rollwalk.scenarios."""
