"""Scripts that generate the shipped robot SDF files (run by hand, not at import)."""
