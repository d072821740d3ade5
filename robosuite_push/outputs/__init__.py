"""What a run leaves behind: the result demo, metrics and plots."""
