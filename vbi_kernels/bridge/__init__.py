"""Bridge kernels: exact multi-span beam modes (dynamic stiffness), roughness, steppers."""
