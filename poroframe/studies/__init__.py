"""Studies over many runs of a scenario — sweeps, sensitivity analyses, calibrations — and the batch execution, parameter ranges, overrides and tables they share."""
