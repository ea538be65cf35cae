"""What the camera sees: the true pinhole camera and the drawing of uncalibrated cameras (no PyBullet), and the
rendered sensor (PyBullet rendering, ArUco detection, marker pose, sensor faults)."""
