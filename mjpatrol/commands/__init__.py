"""One module per CLI leaf command; see :mod:`mjpatrol.cli` for the protocol."""
