"""Bridge kernels: exact multi-span beam modes (dynamic stiffness), the modal bridge, roughness, static influence lines."""
