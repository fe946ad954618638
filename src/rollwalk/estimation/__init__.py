"""rollwalk.estimation."""
