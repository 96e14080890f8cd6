"""cavityrom.rom stage."""
