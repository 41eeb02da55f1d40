"""Reference implementations a user would otherwise reach for (plain numpy, AllanTools), used
only by the benchmarks in ``validation/`` as baselines. Not part of the numerical core."""
