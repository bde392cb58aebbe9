"""Simulation: procedural scenes, the MuJoCo world, head camera, monitors, video."""
