"""mjpatrol.sim."""
