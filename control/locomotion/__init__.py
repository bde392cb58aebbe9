"""Locomotion: LIPM/DCM pieces, footstep stepping, swing trajectories, the walking controller,
the velocity command layer and the path follower."""
