"""Generators of parametric part models (pegs, pin headers, holes) into a cache."""
