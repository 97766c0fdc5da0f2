"""Vehicle kernels: 2-DOF vehicle in contact, free flight and impact; kinematics."""
