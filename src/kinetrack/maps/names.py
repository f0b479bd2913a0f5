"""The names of the bundled maps: their one home (the scenario model's choices and the
generators both read it)."""

MAP_NAMES = ("open", "cave", "office")
"""The bundled maps (:func:`kinetrack.maps.bundled_map`)."""
