"""VSeM ankle prosthesis CAN driver, safety layer and simulated device."""
