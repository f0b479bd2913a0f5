"""Sub-models: motion, exchange and estimator kernels."""
