"""The paper's experiments: Section 4, Section 5 and its future work, the report, ``reproduce``."""
