"""Simulated vehicles: the paper's plant, shared disturbance models, and (later) the MAVLink mock."""
