"""The records that kernels take and return: typed, immutable, named.

(Longer than 600 lines on purpose: every record of the hot path in one place, each field with
its unit; declarations only, no logic.)

Each record is a ``typing.NamedTuple``. Numba passes them by value and reads
their fields by name, so the hot path has no index constants. A record's
vector fields are tuples of floats (3-vectors, or a row-major 9-tuple for a
3x3 matrix); options are integer enums. :mod:`omms.sim.pack` builds the records
of a run from its scenario, with every number a float where a float is
declared (numba would otherwise compile a second version for ints).

The time series (:data:`COLUMNS`) is the concatenation of the fields of the
row records :class:`TruthRow`, :class:`ActuationRow`, :class:`PaperLog` and
:class:`MeasuredRow`, in that order: a column is named by the field it comes
from, and no index table is written by hand.

Units are SI; angles in rad. Frames: ``W`` is the world frame OXY, ``P`` the
platform frame CX0Y0 (Fig. 2a).
"""
from __future__ import annotations

import enum
from typing import Annotated, NamedTuple, get_type_hints

__all__ = ["Friction", "Kind", "DisturbanceMode", "ThetaDDd", "QddRef", "OmegaDot", "PhiDotE",
           "Switching", "Method", "Status", "State", "Input", "Robot", "Disturbance",
           "WheelSlip", "NO_SLIP", "Plant",
           "Measurement", "Reference", "Command", "Setpoints", "Kinematics", "Gains", "Options",
           "Controller", "PaperState", "PaperLog", "AdcChannel", "Estimator", "EstimatorParams",
           "TouchParams", "Contact", "Sensing", "Readings", "SensorState", "SlaveParams", "SlaveState",
           "Servo", "ServoState", "Limits", "Applied", "LoopState", "Run", "TruthRow",
           "ActuationRow", "MeasuredRow", "ROW_RECORDS", "COLUMNS", "COLUMN_UNITS",
           "enum_names"]


# --------------------------------------------------------------------------- units

# The time-series columns' units, declared once, as the row records' field types
# (``typing.Annotated``: a float, its unit the metadata; numba reads the values, not the
# annotations). :data:`COLUMN_UNITS` is read from them.
Sec = Annotated[float, "s"]
Metre = Annotated[float, "m"]
Metre2 = Annotated[float, "m^2"]
Rad = Annotated[float, "rad"]
MetrePerSec = Annotated[float, "m/s"]
RadPerSec = Annotated[float, "rad/s"]
MetrePerSec2 = Annotated[float, "m/s^2"]
RadPerSec2 = Annotated[float, "rad/s^2"]
Newton = Annotated[float, "N"]
NewtonMetre = Annotated[float, "N m"]
Volt = Annotated[float, "V"]
Count = Annotated[float, ""]


# --------------------------------------------------------------------------- options


class Friction(enum.IntEnum):
    """Friction model of Eq. 14 (omms.model.disturbance)."""
    NONE = 0
    RANDOM = 1
    BINARY = 2
    COULOMB = 3
    CONSTANT = 4
    SLIP = 5


class Kind(enum.IntEnum):
    """The built-in control law."""
    PAPER = 0    # KC + ISMC + DSMC (Section 3)
    PID = 1      # the PID baseline on the slave loops (omms.model.controllers.PIDGains)


class DisturbanceMode(enum.IntEnum):
    """What Eqs. 22 and 38 use for tau_1d and u_d."""
    KNOWN = 0      # the true values (the paper's simulation)
    UNKNOWN = 1    # nothing
    OBSERVER = 2   # a disturbance observer's estimates


class ThetaDDd(enum.IntEnum):
    """Eq. 22's ddtheta_d."""
    DIFFERENCE = 0
    ZERO = 1


class QddRef(enum.IntEnum):
    """Eq. 38's reference acceleration."""
    REFERENCE = 0
    DIFFERENCE = 1
    ZERO = 2


class OmegaDot(enum.IntEnum):
    """Eq. 40's d(omega_c)/dt."""
    COMMANDED = 0
    DIFFERENCE = 1
    ZERO = 2


class PhiDotE(enum.IntEnum):
    """The Phi_E rate inside dA/dt of Eq. 21."""
    COMMANDED = 0
    MEASURED = 1


class Switching(enum.IntEnum):
    """The switching function of Eqs. 26/40 or 44-46."""
    SAT = 0     # Eq. 46
    SIGN = 1    # Eqs. 26, 40
    NONE = 2    # no switching term: computed torque


class Method(enum.IntEnum):
    """Rate estimator (omms.sensors.VelocityEstimatorSpec)."""
    DIFFERENCE = 0
    LOWPASS = 1
    ALPHA_BETA = 2


class Status(enum.IntEnum):
    """How a run stands."""
    RUNNING = 0
    COMPLETED = 1
    SINGULAR = 2      # arm Jacobian singular
    BAD_COMMAND = 3   # non-finite command
    DIVERGED = 4      # non-finite plant state


def enum_names(e) -> tuple:
    """The lower-case names of an option enum, in value order (the scenario's spellings)."""
    return tuple(m.name.lower() for m in sorted(e, key=int))


# --------------------------------------------------------------------------- plant


class State(NamedTuple):
    """State ``x`` of the analytic plant (Eqs. 12 and 18), in W and P."""
    X_C: float        # m, platform position in W
    Y_C: float        # m
    Phi_C: float      # rad, platform heading
    theta1: float     # rad, joint angles (P)
    theta2: float
    theta3: float
    dX_C: float       # m/s, platform velocity in W
    dY_C: float
    dPhi_C: float     # rad/s
    dtheta1: float    # rad/s
    dtheta2: float
    dtheta3: float
    wheel1: float     # rad, wheel angles (Eq. 6 integrated; only the encoders read them)
    wheel2: float
    wheel3: float


class Input(NamedTuple):
    """Input of the analytic plant, held over an integration step."""
    u: tuple          # V, wheel motor voltages (Eq. 11)
    tau: tuple        # N m, joint torques (Eq. 18)
    n_M: tuple        # 1, friction samples for f_M1..3 (omms.model.disturbance)
    n_A: tuple        # 1, friction samples for f_A1..3


class Robot(NamedTuple):
    """Physical parameters of the robot (Table 1): the true plant's or a controller's model."""
    m: float          # kg, platform mass
    I: float          # kg m^2, yaw inertia about C
    L: float          # m, wheel centre to C
    r: float          # m, wheel radius
    alpha: float      # N/V, Eq. 11
    beta: float       # kg/s, Eq. 11
    L1: float         # m, link lengths
    L2: float
    L3: float
    m1: float         # kg, link masses
    m2: float
    m3: float
    g: float          # m/s^2 (only the printed appendix uses it)
    printed: bool     # arm dynamics exactly as printed in the appendix
    coupled: bool     # the arm and the platform act on each other (omms.kernels.coupling)


class Disturbance(NamedTuple):
    """Disturbances acting on the true plant (Section 5.1, omms.model.disturbance)."""
    friction: int         # Friction
    fM_max: float         # N
    fA_max: float         # N
    axial: bool           # include the axle-direction forces f_A
    slip_velocity: float  # m/s
    coulomb_fraction: float
    viscous: float        # N s/m
    random_fraction: float
    tau_amplitude: tuple  # N m, tau_1d amplitudes
    tau_omega: float      # rad/s


class WheelSlip(NamedTuple):
    """How the true wheels roll on the floor (omms.model.wheels): with ``on`` false, Eq. 6."""
    on: bool              # the wheels slip (else the wheel angles integrate Eq. 6 exactly)
    radius: tuple         # m, each wheel's mean rolling radius
    ripple: float         # 1, relative amplitude of the roller-pitch ripple of the radius
    rollers: float        # 1, rollers per wheel (the ripple's period: 2 pi / rollers rad)
    phase: tuple          # rad, the ripple's phase at wheel angle 0
    compliance: tuple     # 1/N, longitudinal slip ratio per newton of drive force (c / N_i)
    axial: tuple          # 1, rim travel per unit of travel along the axle (axial creep)


#: The wheels of Eq. 6: no slip (every built-in scenario).
NO_SLIP = WheelSlip(False, (0.0, 0.0, 0.0), 0.0, 0.0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0),
                    (0.0, 0.0, 0.0))


class Plant(NamedTuple):
    """The true analytic plant's parameters ``p`` of ``f(t, x, u, p)``."""
    robot: Robot
    disturbance: Disturbance
    wheels: WheelSlip = NO_SLIP


# --------------------------------------------------------------------------- the controller's view


class Measurement(NamedTuple):
    """What the controller is given at a control tick (omms.kernels.sensing).

    The first four fields come from the sensor model; ``u_applied``,
    ``tau_applied`` and ``clipped`` from the actuator layer (what acted over the
    last period: the mean after the slaves, the delay and the limits). In the
    paper's "disturbance known" mode ``tau_1d`` and ``f_d`` hold the true
    disturbance (Eqs. 22 and 38); otherwise they are NaN.
    """
    q_WC: tuple         # m, m, rad: platform posture in W
    dq_WC: tuple        # m/s, m/s, rad/s: its rate in W
    theta: tuple        # rad, joint angles
    dtheta: tuple       # rad/s, joint rates
    u_applied: tuple    # V, mean wheel voltages over the last period
    tau_applied: tuple  # N m, mean joint torques over the last period
    clipped: tuple      # 6 booleans: the channels (u1..3, tau1..3) the limits clipped
    tau_1d: tuple       # N m, the arm disturbance (known mode only)
    f_d: tuple          # N, N, N m: the friction disturbance of Eq. 14 (known mode only)


class Reference(NamedTuple):
    """The reference point R at a sample (omms.model.path.Path.reference), in W."""
    q_R: tuple          # m, m, rad
    V_R: tuple          # m/s, m/s, rad/s
    A_R: tuple          # m/s^2, m/s^2, rad/s^2


class Command(NamedTuple):
    """The six actuator inputs."""
    u: tuple            # V, wheel motor voltages u1..u3
    tau: tuple          # N m, joint torques tau_M1..3


class Setpoints(NamedTuple):
    """What the slaves track between the master's ticks (Section 4.4, omms.kernels.slaves)."""
    dtheta: tuple       # rad/s, joint rates at the tick
    ddtheta: tuple      # rad/s^2, their commanded rate of change
    dq_WC: tuple        # m/s, m/s, rad/s, platform velocity in W at the tick
    ddq_WC: tuple       # m/s^2, m/s^2, rad/s^2: its commanded rate of change, W


class Kinematics(NamedTuple):
    """End-effector kinematics and errors from a measurement (or the true state).

    Computed once per tick (omms.kernels.endeffector.kinematics) and shared by the
    laws and the log; ``c_C, s_C`` and ``c_E, s_E`` are the cosine and sine of
    Phi_C and Phi_E.
    """
    p_PE: tuple         # m, m, rad: E in P (Eq. 16)
    J: tuple            # Jacobian of Eq. 17, row-major 9-tuple
    q_WE: tuple         # m, m, rad: E in W (Eqs. 15-16)
    V_WE: tuple         # m/s, m/s, rad/s: its velocity in W (Eq. 15)
    detJ: float         # m^2
    e_o: tuple          # m, m, rad: tracking error (Eq. 19)
    e: tuple            # m, m, rad: posture error (Eq. 34)
    de: tuple           # m/s, m/s, rad/s: its rate (Eq. 35)
    c_C: float
    s_C: float
    c_E: float
    s_E: float


class Gains(NamedTuple):
    """Controller gains (omms.model.controllers.Gains, PIDGains), SI."""
    K: tuple            # 1/s, Eq. 21
    Kv: tuple           # 1/s, Eq. 25
    k: tuple            # 1/s, Eq. 37
    Pv: tuple           # rad/s^2, Eqs. 26/44
    Qv: tuple           # 1/s
    P: tuple            # m/s^2, Eqs. 40/45
    Q: tuple            # 1/s
    delta: float        # Eq. 46's boundary layer: rad/s for S_v, m/s (and rad/s) for S
    theta_d: tuple      # rad, the desired posture (Section 3.2)
    observer_bandwidth: tuple  # rad/s, arm and platform
    posture_kp: tuple   # 1/s, PID baseline
    posture_ki: tuple   # 1/s^2, PID baseline


class Options(NamedTuple):
    """Controller options as integer enums (omms.model.controllers.ControllerSpec)."""
    kind: int           # Kind
    disturbance: int    # DisturbanceMode
    theta_dd_d: int     # ThetaDDd
    qdd_ref: int        # QddRef
    omega_dot: int      # OmegaDot
    phi_dot_E: int      # PhiDotE
    switching: int      # Switching
    anti_windup: bool
    coupling: bool      # the coupling terms in the model (omms.kernels.coupling)


class Controller(NamedTuple):
    """Everything a built-in law needs besides the measurement: constant over a run."""
    model: Robot        # the controller's own model of the robot
    gains: Gains
    options: Options
    T: float            # s, control period
    p_P: tuple          # m, m, rad: the target point P in P (Eq. 33, model lengths)


class PaperState(NamedTuple):
    """The memory of the paper's laws (and the baselines) between ticks."""
    Iv: tuple           # rad, integral of e_v (Eq. 25)
    dtheta_d_prev: tuple  # rad/s, last dtheta_d (for Eq. 22's ddtheta_d)
    omega_c_prev: float   # rad/s
    V_E_prev: tuple     # last V_E: m/s, m/s, rad/s, W
    started: bool       # a previous sample exists
    tau_1d_hat: tuple   # N m, the estimate (or known value) used for tau_1d
    f_d_hat: tuple      # N, N, N m, likewise for f_d
    dtheta_prev: tuple  # rad/s, last measured joint rates (observer)
    dq_WC_prev: tuple   # m/s, m/s, rad/s: last measured platform velocity, W (observer)
    Ie: tuple           # m, m, rad s: integral of the posture error (PID baseline)


class PaperLog(NamedTuple):
    """What the paper's laws computed at a tick (time-series columns; NaN for a user law)."""
    de4: MetrePerSec          # posture error rate (Eq. 35), platform frame
    de5: MetrePerSec
    de6: RadPerSec
    ev1: RadPerSec            # joint rate error (Eq. 24)
    ev2: RadPerSec
    ev3: RadPerSec
    Sv1: RadPerSec            # integral sliding surface (Eq. 25)
    Sv2: RadPerSec
    Sv3: RadPerSec
    S4: MetrePerSec           # differential sliding surface (Eq. 37)
    S5: MetrePerSec
    S6: RadPerSec
    mu1: RadPerSec2           # the ISMC's auxiliary input (Eq. 44)
    mu2: RadPerSec2
    mu3: RadPerSec2
    eta1: MetrePerSec2        # the DSMC's auxiliary input (Eq. 45), W
    eta2: MetrePerSec2
    eta3: RadPerSec2
    dtheta1_d: RadPerSec      # the kinematic controller's joint rates (Eq. 21)
    dtheta2_d: RadPerSec
    dtheta3_d: RadPerSec
    ddtheta1_d: RadPerSec2    # their difference (Eq. 22)
    ddtheta2_d: RadPerSec2
    ddtheta3_d: RadPerSec2
    domega_c: RadPerSec2      # the d(omega_c)/dt in Delta_1 (Eq. 40)
    taud_hat1: NewtonMetre    # the tau_1d the laws used (known, estimated or 0)
    taud_hat2: NewtonMetre
    taud_hat3: NewtonMetre
    fd_hat1: Newton           # the f_d the laws used, W
    fd_hat2: Newton
    fd_hat3: NewtonMetre


# --------------------------------------------------------------------------- sensors


class AdcChannel(NamedTuple):
    """A potentiometer read through an ADC (omms.kernels.adc)."""
    x_min: float        # position at 0 V (m or rad)
    x_span: float       # electrical travel (m or rad)
    vref: float         # V
    levels: float       # 2^bits
    noise_lsb: float    # LSB rms
    linearity: float    # peak independent-linearity error, fraction of full scale


class Estimator(NamedTuple):
    """State of a rate estimator on three channels (omms.kernels.estimation)."""
    pos: tuple          # last position, or the position estimate (alpha-beta)
    rate: tuple         # rate estimate


class EstimatorParams(NamedTuple):
    """A rate estimator's parameters (omms.sensors.VelocityEstimatorSpec)."""
    method: int         # Method
    T: float            # s
    a: float            # low-pass coefficient
    alpha: float        # alpha-beta gains
    beta: float


class TouchParams(NamedTuple):
    """The touch sensor of Fig. 6 (omms.sensors.TouchSensorSpec)."""
    roller_radius: float  # m, r_r of Eq. 47
    roller_offset: float  # m, pivot to each roller centre, b
    slider: AdcChannel    # the linear potentiometer (d_e, m)
    bar: AdcChannel       # the rotary potentiometer (psi, rad)
    valid_margin: float   # ADC codes: a reading this close to a range end is not taken


class Contact(NamedTuple):
    """The touch sensor's true geometry against the rail (omms.kernels.touch.contact)."""
    d_e: float          # m, slider displacement along link 3 from E
    psi: float          # rad, bar angle
    X_Rs: float         # m, the rail point R* under the pivot, W
    Y_Rs: float
    Phi_Rs: float       # rad, the rail's heading there
    s_Rs: float         # m, its arc length
    kappa_Rs: float     # 1/m, the rail's curvature there
    residual: float     # m, of the contact equations
    ok: bool            # both rollers touch and the slider is within its stroke


class Sensing(NamedTuple):
    """The sensor layer of a run: constants drawn at power-up, and the touch sensor."""
    hardware: bool        # encoders, potentiometers and odometry; else exact values
    touch: bool           # the touch sensor corrects the odometric pose (Eq. 47)
    k_joint: float        # joint encoder counts per rad
    k_wheel: float        # wheel encoder counts per rad
    estimator: EstimatorParams
    theta0: tuple         # rad, absolute joint angles at power-up, from the potentiometers
    theta_ref: tuple      # rad, true joint angles at power-up (the encoders count from them)
    phase_joint: tuple    # encoder count fractions at power-up, [0, 1)
    phase_wheel: tuple
    wheel_ref: tuple      # rad, true wheel angles at power-up
    touch_params: TouchParams
    tables: object        # (3, n + 1, 5) array: rail as laid, its roller-centre curve, rail as planned
    touch_noise: object   # (samples, 2) array of standard normal samples
    tape: bool            # an absolute scale along the rail gives the along-track position
    tape_params: tuple    # (scale error 1, zero m, resolution m): omms.sensors.tape


class Readings(NamedTuple):
    """What the sensor hardware gives at a tick, raw (omms.kernels.sensing.raw_readings).

    Encoder counts are integer-valued floats, counted from power-up; the touch sensor's
    potentiometers are ADC codes. The master turns them into a Measurement
    (omms.kernels.sensing.process); on the robot they travel as bytes (omms.system).
    """
    joint_counts: tuple   # 3 counts: joint encoders
    wheel_counts: tuple   # 3 counts: wheel encoders
    touch_ok: bool        # the touch sensor was read (its validity: omms.kernels.touch.valid)
    slider_code: float    # ADC code of the touch sensor's linear potentiometer (d_e)
    bar_code: float       # ADC code of its rotary potentiometer (psi)
    tape_code: float      # the tape's reading in resolution steps (0 without it)


class SensorState(NamedTuple):
    """What the sensor layer remembers between ticks (hardware sensors)."""
    q_WC: tuple           # m, m, rad: the odometry pose, W
    wheel_prev: tuple     # rad, wheel encoder angles at the last tick
    joints: Estimator     # joint rate estimator
    wheels: Estimator     # wheel rate estimator


# --------------------------------------------------------------------------- slaves and actuators


class SlaveParams(NamedTuple):
    """The slave servo loops of Section 4.4 (omms.model.hierarchy.HierarchySpec)."""
    on: bool
    steps: int            # slave samples per master period
    ramp: bool            # set-points ramp between master ticks
    joint_kp: tuple       # 1/s
    joint_ki: tuple       # 1/s^2
    wheel_kp: tuple       # V s/rad
    wheel_ki: tuple       # V/rad
    J: tuple              # kg m^2, each joint's nominal inertia (M1_ii at theta_d)


class SlaveState(NamedTuple):
    """What the slaves remember between their samples."""
    I_joint: tuple        # rad, integrals of the joint rate errors
    I_wheel: tuple        # rad, of the wheel rate errors
    joint_prev: tuple     # rad, joint encoder angles at the last slave sample
    wheel_prev: tuple     # rad, wheel encoder angles likewise
    started: bool


class Limits(NamedTuple):
    """Actuator limits (omms.model.actuators.ActuatorSpec); 0 means none."""
    u_max: float          # V
    tau_max: tuple        # N m
    delay: bool           # one sample of computation delay


class Applied(NamedTuple):
    """What acted over the last period: the mean command and the clip flags."""
    u: tuple              # V
    tau: tuple            # N m
    clipped: tuple        # 6 booleans, u1..3 then tau1..3


class Servo(NamedTuple):
    """What the slaves need (constant over a run)."""
    slaves: SlaveParams
    limits: Limits
    hardware: bool        # slaves read their encoders (else exact rates)
    k_joint: float
    k_wheel: float
    theta_ref: tuple
    phase_joint: tuple
    wheel_ref: tuple
    phase_wheel: tuple
    L: float              # m, the controller's wheel distance
    r: float              # m, and wheel radius
    dt: float             # s, slave period


class ServoState(NamedTuple):
    """The slaves' state and what they work from in this period."""
    slaves: SlaveState
    feedforward: Command  # the master's command at the last tick
    rate: tuple           # rad/s, each slave's rate set-point at the tick (wheels 1-3, then
    #                       joints 1-3: omms.kernels.slaves.motor_setpoints, the SETPOINTs)
    slope: tuple          # rad/s^2, its slope


class LoopState(NamedTuple):
    """Everything the sampled-data loop carries from one tick to the next."""
    law: PaperState
    sensors: SensorState
    servo: ServoState
    held: Command         # the command waiting one sample (delay)
    applied: Applied      # what acted over the last period (its sum as it accumulates, its
    #                       mean once the period is over: omms.kernels.slaves.mean_applied)


class Run(NamedTuple):
    """A run's constants: timing, reference, random samples and every parameter record."""
    T: float              # s, control period
    substeps: int         # RK4 steps per control period
    n: int                # index of the last sample
    tk: object            # (n + 1,) sample times, s
    ref: object           # (n + 1, 9) reference: q_R, V_R, A_R (W)
    samples: object       # (n + 1, 6) friction samples (n_M, n_A)
    plant: Plant          # the true analytic plant
    controller: Controller
    sensing: Sensing
    servo: Servo
    p_P: tuple            # m, m, rad: the target point with the true link lengths
    exact: bool           # the measured kinematics are the true ones (ideal sensors, exact geometry)


# --------------------------------------------------------------------------- the time series


class TruthRow(NamedTuple):
    """The true robot at a tick (time-series columns)."""
    t: Sec
    X_R: Metre                # the reference, W
    Y_R: Metre
    Phi_R: Rad
    X_E: Metre                # the end-effector, W
    Y_E: Metre
    Phi_E: Rad
    X_C: Metre                # the platform, W
    Y_C: Metre
    Phi_C: Rad
    theta1: Rad               # joint angles
    theta2: Rad
    theta3: Rad
    dX_C: MetrePerSec         # the platform's velocity, W
    dY_C: MetrePerSec
    dPhi_C: RadPerSec
    dtheta1: RadPerSec        # joint rates
    dtheta2: RadPerSec
    dtheta3: RadPerSec
    e1: Metre                 # tracking error (Eq. 19), end-effector frame
    e2: Metre
    e3: Rad
    e4: Metre                 # posture error (Eq. 34), platform frame
    e5: Metre
    e6: Rad
    vE: MetrePerSec           # the end-effector's speed
    w1: RadPerSec             # wheel speeds (Eq. 6)
    w2: RadPerSec
    w3: RadPerSec
    fd1: Newton               # the friction disturbance of Eq. 14, W
    fd2: Newton
    fd3: NewtonMetre
    taud1: NewtonMetre        # the arm disturbance tau_1d
    taud2: NewtonMetre
    taud3: NewtonMetre


class ActuationRow(NamedTuple):
    """The command applied at a tick, after the slaves, the delay and the limits."""
    u1: Volt
    u2: Volt
    u3: Volt
    tau1: NewtonMetre
    tau2: NewtonMetre
    tau3: NewtonMetre
    nsat: Count               # channels the limits clipped


class MeasuredRow(NamedTuple):
    """The errors as the controller measured them."""
    e1_meas: Metre
    e2_meas: Metre
    e3_meas: Rad
    e4_meas: Metre
    e5_meas: Metre
    e6_meas: Rad
    detJ: Metre2


#: The records one time-series row is made of, in column order.
ROW_RECORDS = (TruthRow, ActuationRow, PaperLog, MeasuredRow)
#: Columns of the time series, one row per control step (SI units, angles in rad).
COLUMNS = tuple(f for rec in ROW_RECORDS for f in rec._fields)


def _units(rec) -> dict:
    hints = get_type_hints(rec, include_extras=True)
    return {f: hints[f].__metadata__[0] for f in rec._fields}


#: The unit of each column of :data:`COLUMNS`, SI ("" for a count), read from the row
#: records' field types. Machine-readable for omms.sim.result.SimulationResult.units,
#: to_pandas and the Parquet file's metadata.
COLUMN_UNITS = {f: u for rec in ROW_RECORDS for f, u in _units(rec).items()}
