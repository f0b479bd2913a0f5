"""Replay of logged robots and targets (docs/model.md section 12, "Replay of logged
tracks"): track files (``files``), ROS bags (``bags``), presence and resampling
(``tracks``), and what a replay writes (``outputs``)."""
