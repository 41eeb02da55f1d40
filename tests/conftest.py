from sim.imu_models import x64  # noqa: F401  (the project's one float64 switch)
