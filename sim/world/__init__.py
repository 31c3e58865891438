"""Outside the robot: force profiles, contacts, walls, the force sensor and its faults."""
