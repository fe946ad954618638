"""rollwalk.planning."""
