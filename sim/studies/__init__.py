"""Beyond the paper: sweeps, robustness, stability map, other arms, sensitivities."""
