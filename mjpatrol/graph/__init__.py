"""Graph patrol (issue 14): patrolling_sim's patrol graphs, the field's strategies and one
event-driven executor. Pure: numpy / scipy / networkx only, no MuJoCo."""
