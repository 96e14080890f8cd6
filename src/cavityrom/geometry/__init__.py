"""cavityrom.geometry stage."""
