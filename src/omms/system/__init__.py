"""The control system of Sections 4.3-4.4 as software that runs (docs/control-system.md).

A master process runs the control tick of omms.simulate every 10 ms; one slave per motor
(firmware in portable C, ``firmware/``) closes the motor's servo loop at 1 kHz; a robot
process simulates the lines, the devices and the plant (the analytic plant or the MuJoCo
twin), in lockstep with the master or on the wall clock; or the master runs alone against
serial devices. Master, slaves and sensors talk only through bytes over serial links
(docs/protocol.md).

=============  ===================================================================
module         content
=============  ===================================================================
protocol       framing, CRC, the messages and their encoding; the byte parser
firmware       builds the C slave firmware with the system compiler; its binding
link           serial ports (8N1, no flow control), the master's end of a link
wire           the simulated line: bytes in time, faults, collisions
faults         ``--faults``: what to break, and when
counts         the master's encoder tracks (late data, prediction, restarts)
clock          the master's clocks: the wall clock, lockstep
master         the master process's logic: the tick over the links
robot          the robot process: the lines, the slaves, the sensor board, the plant
hub            a multi-drop bus of pseudo-terminals (no hardware needed)
agreement      a run against the offline run of the same scenario
realtime       ``omms realtime``: starts the parts, ends them together, merges their logs
=============  ===================================================================
"""
