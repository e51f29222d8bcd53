"""What the robot and its world are: Table 1's parameters (``params``), the path of Fig. 9
(``path``), the disturbance of Eq. 14 (``disturbance``), the wheels' slip (``wheels``), the
actuators' limits (``actuators``), Section 4.4's hierarchy (``hierarchy``), the controllers'
options and gains (``controllers``), and the kinds of plant and of run status (``kinds``).

Specs only: frozen, validated dataclasses with units, read by ``omms.scenario``; nothing here
simulates."""
