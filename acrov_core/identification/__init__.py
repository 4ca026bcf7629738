"""From recordings to plants: identification, calibration on the thesis' tables, and reruns of a recording."""
