"""Must-fire / must-not-fire matrices, robustness sweeps and timing audits."""
