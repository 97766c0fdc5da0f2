"""What the bridge and vehicle kernels share: ParameterError and value checks, the time steppers."""
