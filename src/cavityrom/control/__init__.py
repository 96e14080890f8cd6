"""cavityrom.control stage."""
