"""Benchmarks behind `precise-insert bench NAME`: one module per NAME with
`add_arguments(parser)`, `run(args, scenario) -> dict` and `format_human(result)`."""
