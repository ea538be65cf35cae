"""What the camera sees: the true pinhole camera and the drawing of uncalibrated cameras (no PyBullet), the feature
sensors behind one interface (``feature``: analytic projection, or the rendered sensor), and the rendered sensor
itself (PyBullet rendering, ArUco detection, marker pose, sensor faults)."""
