"""What the robot's own sensors say: the head camera's pose from the estimated joints, the planner's targets lifted
with it, and the table and objects measured by the depth stream. Only the robot's data, never simulator truth."""
