"""The control side: everything the control loop's thread runs (supervisor, modes, failsafes, alerts, the loop, the recording)."""
