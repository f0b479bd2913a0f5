"""Engine: state, compiled kernels and the simulate() wrapper."""
