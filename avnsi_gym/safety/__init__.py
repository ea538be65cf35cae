"""Safety monitoring: clearance, contact, ISO/TS 15066 separation and force limits, the episode summary.

It takes distances and velocities; it does not know PyBullet.
"""
