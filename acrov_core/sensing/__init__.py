"""What the vehicle measures: the sensors, their faults, the sample checks, the oscillation detector, the hardware link's wire codec."""
