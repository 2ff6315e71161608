"""mjpatrol.formation."""
