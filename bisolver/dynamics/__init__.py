"""The dynamics layer: imposed flows, the solver settings, the time schemes and their one
step loop, mesh motion, the closed-loop ``Stepper``, ``simulate`` and its ``Trajectory``
(imports only from ``bie`` and ``surface``)."""
