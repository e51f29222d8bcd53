"""Running a scenario: the kernels' records from the specs (``pack``), the plants (``plants``),
the loop with a law (``simulation``, ``laws``), the result (``result``), Section 5.2 against
the twin (``experiment``) and dead reckoning of a run (``odometry``)."""
