"""The closed loop: plant, sensors, controller and recorder stepped together (Python and compiled engines)."""
