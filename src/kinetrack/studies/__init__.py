"""Studies: definitions (catalog), runner, executors and the results store."""
