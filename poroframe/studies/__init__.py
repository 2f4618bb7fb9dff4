"""Studies over many runs of a scenario: sweeps, sensitivity analyses, calibrations, and the batch
execution they share."""
