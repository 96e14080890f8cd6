"""cavityrom.fem stage."""
