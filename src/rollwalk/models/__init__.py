"""rollwalk.models."""
