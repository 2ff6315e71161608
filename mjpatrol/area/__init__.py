"""Part I of the dissertation: area patrol (Spanning-Tree Patrolling). Pure: no MuJoCo, no I/O
beyond the map loaders in :mod:`mjpatrol.area.grid`."""
