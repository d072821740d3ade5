"""From pushes to controller actions: the IK(f, n) layer."""
