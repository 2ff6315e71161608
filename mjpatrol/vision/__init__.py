"""mjpatrol.vision."""
