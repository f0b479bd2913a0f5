"""Animations of one run: a simulated one (``simulation``) or the replay of a log
(``replay``), as GIF, MP4 or a still PNG of the last frame."""
