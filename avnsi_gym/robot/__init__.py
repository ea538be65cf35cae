"""The robot: UR5 DH kinematics, inverse kinematics of the feature axis, limits (no PyBullet)."""
