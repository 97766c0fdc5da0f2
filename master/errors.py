"""The error types the master and the CLI catch.

Each kernel package carries its own copy of ``errors.py`` (the FMUs bundle them apart), so
there are two ParameterError classes with one interface (``field``, ``value``, ``reason``).
"""
from vbi_bridge.errors import ParameterError as BridgeParameterError
from vbi_vehicle.errors import ParameterError as VehicleParameterError

PARAMETER_ERRORS = (BridgeParameterError, VehicleParameterError)

__all__ = ["PARAMETER_ERRORS"]
