"""The vehicle itself: kinematics, rigid-body dynamics (App. E), hydrostatics, thrusters and their allocation, propellers, the environment."""
