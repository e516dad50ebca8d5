"""Metrics and reports. The metric functions are pure (NumPy in, numbers out) so that training can use them
for validation and the scripts and notebooks for reporting."""
