"""Quadruped locomotion: leg kinematics, trot gait, odometry, head control (docs/quadruped.md)."""
