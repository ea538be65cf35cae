"""The scene around the robot: scenario specs, layout drawing, obstacles and their scripted motion (no PyBullet)."""
