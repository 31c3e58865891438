"""Presentation: figures and the meshcat viewer."""
