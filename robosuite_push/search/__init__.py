"""Choosing the push of each control step: the report's random search and the baseline."""
