"""Part II of the dissertation: fence (open polyline) patrol, FOP and its analytic models. Pure."""
