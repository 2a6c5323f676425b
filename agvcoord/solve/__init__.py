"""Online: the solve driver and the machinery every method shares."""
