"""Part III: formation controllers (pure: no MuJoCo, no I/O). docs/formations.md.

Both engines drive every robot through one interface: build an
:class:`~mjpatrol.formation.interface.Observation` from the robot's own sensors, call
``controller.step(t, obs)``, carry out the :class:`~mjpatrol.formation.interface.Command`.

- :mod:`.shape`: Formation, Slot (monitoring graph, l_d, ψ_d), :func:`.shape.triangle`
- :mod:`.course`: the leader's course and obstacles
- :mod:`.leader`: LeaderController (course, own-body obstacle avoidance)
- :mod:`.lpsi`: visual separation-bearing control (Desai et al.)
- :mod:`.comm`: communication open loop (broadcast, SE(2) projection, slot tracking)
- :mod:`.combine`: multiplexing, fusing, adaptive
- :mod:`.followers`: controllers by name (:func:`.followers.make_follower`)
- :mod:`.team`: one formation's controllers wired to a bus (what an engine instantiates)
- :mod:`.metrics`: ground-truth formation metrics
"""
