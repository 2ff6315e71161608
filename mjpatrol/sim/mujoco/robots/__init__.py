"""mjpatrol.sim.mujoco.robots."""
