"""The closed loop: its structure, symbolic step, compiled horizon, simulator and linear views."""
