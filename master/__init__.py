"""Solvers: the monolithic reference solver, the co-simulation master and the CLI."""
