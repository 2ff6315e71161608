"""mjpatrol.sim.mujoco.scenes."""
