"""The project's robot models (only the Unitree G1 today)."""
