"""A high-fidelity twin of the OMMS in MuJoCo (issue 4).

:mod:`omms.twin.model` generates the MJCF model from the scenario's parameters
(it needs no MuJoCo); :mod:`omms.twin.plant` is the plant of the closed loop on
it (``plant = "mujoco"``).
"""
