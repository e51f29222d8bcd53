"""From a scenario to the kernels' records: the constants of a run and its initial state.

:func:`run_records` is what :func:`omms.sim.simulation.simulate` hands the loop:
a :class:`~omms.kernels.records.Run` (timing, reference, random samples and every
parameter record), the initial :class:`~omms.kernels.records.State` and
:class:`~omms.kernels.records.LoopState`. Every number is a Python float where
the record declares a float, so that numba compiles the kernels once.

Random draws come from generators seeded by the scenario's seed: the friction
samples from ``default_rng(seed)``, the sensors (encoder phases, potentiometer and
touch-sensor noise) from a stream of their own, ``default_rng([seed, 1])``, so
that switching sensors on does not change the disturbance draws; the start placement and
the pots' mounting (omms.sensors.calibration) from ``default_rng([seed, 2])``.
"""
from __future__ import annotations

import functools
import math

import numpy as np

from .. import engine
from ..model.disturbance import DisturbanceSpec, draw_friction_samples
from ..kernels import adc, arm, endeffector
from ..kernels.records import Applied, Command, Controller, Disturbance, DisturbanceMode, Estimator, Friction, Gains, Kind, Limits, LoopState, OmegaDot, Options, PaperState, PhiDotE, Plant, QddRef, Robot, Run, Sensing, SensorState, Servo, ServoState, SlaveParams, SlaveState, State, Switching, ThetaDDd
from ..model.params import RobotParams
from ..model.wheels import record as wheel_record
from ..sensors import calibration
from ..sensors.tape import tape_params
from ..sensors.touch import draw_touch_noise, touch_tables

__all__ = ["robot_record", "disturbance_record", "gains_record", "options_record",
           "controller_record", "initial_state", "placed_state", "startup_pot_codes", "sensing_records",
           "servo_record",
           "initial_law_state", "initial_loop_state", "run_records"]

_ZERO3 = (0.0, 0.0, 0.0)


def _f3(v) -> tuple:
    return (float(v[0]), float(v[1]), float(v[2]))


def robot_record(robot: RobotParams) -> Robot:
    """The kernels' :class:`Robot` of ``robot`` (effective motor constants, Eq. 11)."""
    pl, a = robot.platform, robot.arm
    return Robot(float(pl.m), float(pl.I), float(pl.L), float(pl.r), float(pl.alpha_eff),
                 float(pl.beta_eff), float(a.L1), float(a.L2), float(a.L3), float(a.m1),
                 float(a.m2), float(a.m3), float(a.g), a.dynamics == "printed",
                 bool(robot.coupled))


def disturbance_record(spec: DisturbanceSpec | None, friction: bool = True) -> Disturbance:
    """The kernels' :class:`Disturbance`; ``None`` is none at all, ``friction=False`` keeps
    only the arm disturbance (the twin, whose friction comes from its contacts)."""
    if spec is None:
        return Disturbance(int(Friction.NONE), 0.0, 0.0, False, 1.0, 0.0, 0.0, 0.0, _ZERO3, 0.0)
    code = spec.friction_code if friction else int(Friction.NONE)
    return Disturbance(code, float(spec.fM_max), float(spec.fA_max), bool(spec.axial),
                       float(spec.slip_velocity), float(spec.coulomb_fraction),
                       float(spec.viscous), float(spec.random_fraction),
                       _f3(spec.tau_amplitude), float(spec.tau_omega))


def gains_record(spec) -> Gains:
    """The kernels' :class:`Gains` of a ControllerSpec (theta_d in rad)."""
    g, pid = spec.gains, spec.pid
    return Gains(_f3(g.K), _f3(g.Kv), _f3(g.k), _f3(g.Pv), _f3(g.Qv), _f3(g.P), _f3(g.Q),
                 float(g.delta), _f3(np.radians(g.theta_d_deg)),
                 (float(g.observer_bandwidth[0]), float(g.observer_bandwidth[1])),
                 _f3(pid.posture_kp), _f3(pid.posture_ki))


def options_record(spec) -> Options:
    """The kernels' :class:`Options` of a ControllerSpec: the option strings as enums."""
    def code(enum, value):
        return int(enum[value.upper()])
    return Options(code(Kind, spec.kind), code(DisturbanceMode, spec.disturbance),
                   code(ThetaDDd, spec.theta_dd_d), code(QddRef, spec.qdd_ref),
                   code(OmegaDot, spec.omega_dot), code(PhiDotE, spec.phi_dot_E),
                   code(Switching, spec.switching), bool(spec.anti_windup),
                   spec.coupling == "model")


def controller_record(scenario) -> Controller:
    """The :class:`Controller` of a scenario: its model, gains, options, period, target."""
    model = robot_record(scenario.model_robot)
    gains = gains_record(scenario.controller)
    return Controller(model, gains, options_record(scenario.controller),
                      float(scenario.sim.dt_control),
                      endeffector.target_point_local(gains.theta_d, model.L1, model.L2,
                                                     model.L3))


def initial_state(scenario) -> State:
    """Plant state at t = 0 from Table 2: the end-effector pose, the joint angles, at rest."""
    a = scenario.robot.arm
    ini = scenario.initial
    th = _f3(scenario.theta0)
    qE = (float(ini.X_E), float(ini.Y_E), math.radians(ini.Phi_E_deg))
    q = endeffector.platform_pose_for(qE, th, a.L1, a.L2, a.L3)
    return State(q[0], q[1], q[2], th[0], th[1], th[2], 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
                 0.0)


def placed_state(scenario, planned: State) -> State:
    """The true plant state at t = 0: ``planned`` (:func:`initial_state`) moved by the
    placement errors of ``sensors.calibration`` (omms.sensors.calibration.draw)."""
    p = calibration.draw(scenario)
    if p.pose == (0.0, 0.0, 0.0) and p.joints == (0.0, 0.0, 0.0):
        return planned
    return planned._replace(X_C=planned.X_C + p.pose[0], Y_C=planned.Y_C + p.pose[1],
                            Phi_C=planned.Phi_C + p.pose[2],
                            theta1=planned.theta1 + p.joints[0],
                            theta2=planned.theta2 + p.joints[1],
                            theta3=planned.theta3 + p.joints[2])


def startup_pot_codes(scenario, x0: State, rng: np.random.Generator) -> np.ndarray:
    """The joints' potentiometer ADC codes at power-up, ``(pot_startup_samples, 3)``.

    The robot at rest in ``x0``; the noise of each reading drawn from ``rng``. Their mean
    value is the absolute offset of the joint encoders (:func:`sensing_records`).
    """
    spec = scenario.sensors
    # The pots as mounted: their offsets (omms.sensors.calibration) shift what they read.
    chans = spec.joint.pot_channels(calibration.draw(scenario).pot_offsets)
    noise = rng.standard_normal(size=(spec.pot_startup_samples, 3))
    th = (x0.theta1, x0.theta2, x0.theta3)
    return np.array([[adc.pot_code(th[i], chans[i], noise[r, i]) for i in range(3)]
                     for r in range(spec.pot_startup_samples)])


def sensing_records(scenario, x0: State, n_samples: int, rng: np.random.Generator,
                    *, planned: State | None = None):
    """``(Sensing, SensorState)`` for plant state ``x0`` at power-up and a run of ``n_samples``.

    With hardware sensors it draws, from ``rng``, the potentiometers' power-up noise
    (``pot_startup_samples`` readings averaged, at rest) and the encoder phases; with
    the touch sensor, then its noise for every sample. ``planned`` is the start the robot
    believes (:func:`initial_state`; default ``x0``): the odometry starts from its pose,
    and with the fixture's homing (omms.sensors.calibration) the joints from its angles.
    """
    planned = x0 if planned is None else planned
    spec = scenario.sensors
    T = scenario.sim.dt_control
    js = spec.joint
    est = spec.velocity.params(T)
    hardware = spec.mode == "hardware"
    touch = spec.tracking == "touch"
    kj, kw = float(js.joint_counts_per_rad), float(js.wheel_counts_per_rad)
    th = (x0.theta1, x0.theta2, x0.theta3)
    wheels = (x0.wheel1, x0.wheel2, x0.wheel3)
    theta0 = ph_j = ph_w = _ZERO3
    if hardware:
        chans = js.pot_channels()
        codes = startup_pot_codes(scenario, x0, rng)
        reads = np.array([[adc.pot_value(c[i], chans[i]) for i in range(3)] for c in codes])
        theta0 = _f3(np.mean(reads, axis=0))
        if calibration.draw(scenario).fixture:
            # Homed in the fixture: the planned angles are the absolute ones (the pots
            # are still read, so that the other draws stay as they were).
            theta0 = (planned.theta1, planned.theta2, planned.theta3)
        ph_j = _f3(rng.random(3))
        ph_w = _f3(rng.random(3))
    if touch:
        tables = touch_tables(scenario.path_model, spec.touch)
        tnoise = draw_touch_noise(n_samples, rng)
    else:
        tables, tnoise = np.zeros((3, 2, 5)), np.zeros((1, 2))
    sn = Sensing(hardware, touch, kj, kw, est, theta0, th, ph_j, ph_w, wheels,
                 spec.touch.params(), tables, tnoise, bool(spec.tape.on), tape_params(scenario))
    if not hardware:
        return sn, SensorState(_ZERO3, _ZERO3, Estimator(_ZERO3, _ZERO3),
                               Estimator(_ZERO3, _ZERO3))
    # At rest at power-up: the estimators start from the first readings and zero rates.
    from ..kernels.sensing import encoder_angles, raw_readings
    th_hat, w_hat = encoder_angles(raw_readings(0, x0, sn, robot_record(scenario.robot)), sn)
    # The odometry starts where the robot was meant to be placed: Table 2's pose.
    q0 = (planned.X_C, planned.Y_C, planned.Phi_C)
    return sn, SensorState(q0, w_hat, Estimator(th_hat, _ZERO3), Estimator(w_hat, _ZERO3))


def servo_record(scenario, sn: Sensing, model: Robot) -> Servo:
    """The :class:`Servo` of a scenario: slaves (Section 4.4), limits and their encoders."""
    h, act = scenario.hierarchy, scenario.actuators
    T = scenario.sim.dt_control
    ns = h.slave_steps if h.enabled else 1
    thd = _f3(np.radians(scenario.controller.gains.theta_d_deg))
    M = arm.mass_matrix(arm.joint_trig(thd), model.m1, model.m2, model.m3, model.L1, model.L2,
                        model.L3, model.printed)
    slaves = SlaveParams(bool(h.enabled), int(h.slave_steps), h.setpoint == "ramp",
                         _f3(h.joint_kp), _f3(h.joint_ki), _f3(h.wheel_kp), _f3(h.wheel_ki),
                         (M[0], M[4], M[8]))
    limits = Limits(float(act.wheel_voltage_limit), _f3(act.joint_torque_limit),
                    act.delay_steps == 1)
    return Servo(slaves, limits, sn.hardware, sn.k_joint, sn.k_wheel, sn.theta_ref,
                 sn.phase_joint, sn.wheel_ref, sn.phase_wheel, model.L, model.r, T / ns)


def initial_law_state() -> PaperState:
    """The built-in laws' state at t = 0: zero integrals, no previous sample."""
    return PaperState(_ZERO3, _ZERO3, 0.0, _ZERO3, False, _ZERO3, _ZERO3, _ZERO3, _ZERO3, _ZERO3)


def initial_loop_state(sensors: SensorState) -> LoopState:
    """The loop's state at t = 0: the laws' and the slaves' at rest, nothing applied yet."""
    zero = Command(_ZERO3, _ZERO3)
    law = initial_law_state()
    servo = ServoState(SlaveState(_ZERO3, _ZERO3, _ZERO3, _ZERO3, False), zero,
                       (0.0,) * 6, (0.0,) * 6)
    return LoopState(law, sensors, servo, zero, Applied(_ZERO3, _ZERO3, (False,) * 6))


@functools.lru_cache(maxsize=8)
def _reference_table(path, n: int, T: float) -> np.ndarray:
    """The reference at samples ``0 .. n`` (``(n + 1, 9)``, read-only): a batch's runs share it."""
    from ..model.path import Path
    ref = Path(path).reference(np.arange(n + 1) * T)
    ref.flags.writeable = False
    return ref


def run_records(scenario, n: int, friction: bool = True):
    """``(Run, State, LoopState)`` of ``scenario`` over samples ``0 .. n``.

    ``friction=False`` leaves the friction formula out of the plant record (the twin,
    whose wheels' friction comes from its contacts; its ``fd`` columns are zero).
    """
    T = float(scenario.sim.dt_control)
    tk = np.arange(n + 1) * T
    ref = _reference_table(scenario.path, int(n), T)
    rng = np.random.default_rng(scenario.seed)
    samples = draw_friction_samples(scenario.disturbance, n + 1, rng, T,
                                    ou_filter=engine.get(scenario.engine).plant.ou_filter)
    if not friction:
        samples = np.zeros_like(samples)
    true = robot_record(scenario.robot)
    plant = Plant(true, disturbance_record(scenario.disturbance, friction),
                  wheel_record(scenario))
    ctl = controller_record(scenario)
    planned = initial_state(scenario)
    x0 = placed_state(scenario, planned)
    sn, ss = sensing_records(scenario, x0, n + 1, np.random.default_rng([scenario.seed, 1]),
                             planned=planned)
    servo = servo_record(scenario, sn, ctl.model)
    p_P = endeffector.target_point_local(ctl.gains.theta_d, true.L1, true.L2, true.L3)
    exact = (not sn.hardware and (ctl.model.L1, ctl.model.L2, ctl.model.L3)
             == (true.L1, true.L2, true.L3))
    run = Run(T, int(scenario.sim.substeps), int(n), tk, ref, samples, plant, ctl, sn, servo,
              p_P, exact)
    return run, x0, initial_loop_state(ss)
