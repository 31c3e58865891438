"""The true robot: plant, friction, joint stops, the finger generator, model errors."""
