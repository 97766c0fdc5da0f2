"""The co-simulation core: the System protocol, the event loop (solver.py) and its two
systems, monolithic (CoupledSystem) and through the FMUs (CosimSystem); no application
code (that is vbi_cosim)."""
