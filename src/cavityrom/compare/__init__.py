"""cavityrom.compare stage."""
