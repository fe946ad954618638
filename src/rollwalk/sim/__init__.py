"""rollwalk.sim."""
