"""The simulated side: the PushBox task, its controller, state cloning and the execution env."""
