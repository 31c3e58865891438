"""Benchmarks of maxwell-control: run ``python -m benchmarks`` from the repository root.

Speed is measured here, in a script that prints numbers, never in timed tests. See
:mod:`benchmarks.run` for what is measured and how.
"""
