"""Generate the MuJoCo model of the OMMS from its parameters (no hand-edited file).

The model (all SI):

* a floor plane with friction ``floor_friction``;
* the platform, a free body. Table 1's ``m`` and ``I`` are the OMP's (Eq. 9
  says "m is the mass of the OMP", "I ... of the OMP"), so the chassis gets
  ``m`` and ``I`` less what the wheels and rollers carry, and the arm comes on
  top. Read as the whole robot's, ``I = 0.19 kg m^2`` would be impossible: the
  arm's point masses alone give 0.159 kg m^2 at the desired posture, and the
  wheels 0.035 (:func:`mass_budget`);
* three omni wheels at ``a_i = 0, 120, 240 deg``, at distance ``L`` from C, radius ``r``.
  - Each hinge's axis points from the wheel towards C, so a positive wheel rate
    drives the platform along ``D_i = [-sin a_i, cos a_i]`` (Eqs. 3-5).
  - ``rollers`` passive rollers sit on each rim. Each is an ellipsoid free to
    spin about its own axis, tangent to the rim. The default wheel (issue 13)
    has twelve near-spherical rollers in the wheel's plane, overlapping (they
    never touch each other), whose envelope is the radius-r circle within
    0.7 um: it rolls without the hand-over dips that made the six-roller wheel
    of issue 4 (:data:`ROLLERS6`, the golden files' wheel) cog
    (:func:`profile_slope`, :func:`cogging_torque`);
* the three-link arm on top of C: hinges about vertical axes, point masses at
  the link centres (assumption 2; a small inertia keeps MuJoCo's inertia
  matrices positive definite);
* actuators:
  - the wheels follow Eq. 11 at the rim: torque ``r (alpha u - beta r w)``, as
    MuJoCo's affine ``general`` actuator (gain ``alpha r``, velocity bias
    ``-beta r^2``), with ``u`` in volts, limited to ``+-voltage_limit``;
  - the joints are torque motors limited to ``+-joint_torque_limit``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..config import ConfigError, nonnegative, one_of, param, positive
from ..model.params import RobotParams

__all__ = ["TwinSpec", "build_mjcf", "mass_budget", "rolling_radius_profile", "profile_slope",
           "cogging_torque", "ROLLERS6", "ROLLERS6_OVERRIDES", "WHEEL_JOINTS", "ARM_JOINTS"]

WHEEL_JOINTS = ("wheel1", "wheel2", "wheel3")
WHEEL_MODELS = ("rollers", "capsule")
ARM_JOINTS = ("joint1", "joint2", "joint3")


@dataclass(frozen=True)
class TwinSpec:
    """Parameters of the twin that the paper does not give (all assumptions)."""

    wheel_model: str = param("rollers", "", "'rollers': hinge plus passive rollers (Fig. 7(b)); "
                             "'capsule': one capsule per wheel with anisotropic contact "
                             "friction (the cheap model)", one_of(*WHEEL_MODELS))
    rollers: int = param(12, "", "assumption: twelve overlapping rollers, whose envelope is "
                         "the radius-r circle within 0.7 um (issue 13; Fig. 7(b) shows six: "
                         "ROLLERS6)", positive)
    roller_radius: float = param(0.038, "m", "assumption: semi-axis across the roller, less "
                                 "than robot.platform.r; near r, so that the rollers are "
                                 "near-spheres round the hub and their profiles flat", positive)
    roller_half_length: float = param(0.039014, "m", "semi-axis along the roller's axis: the "
                                      "least worst slope of the rolling radius for "
                                      "roller_radius at r = 0.04 m (profile_slope)", positive)
    wheel_mass: float = param(0.3, "kg", "assumption", positive)
    roller_mass: float = param(0.005, "kg", "assumption: 60 g of rollers a wheel, as the "
                               "six-roller wheel's", positive)
    arm_height: float = param(0.15, "m", "assumption: arm plane above the wheel axles",
                              nonnegative)
    floor_friction: float = param(0.8, "", "assumption: rubber on a smooth floor", positive)
    axial_friction: float = param(0.003, "", "capsule model: friction along the axle, "
                                  "standing for the rollers' bearings; below 1e-3 the capsule "
                                  "oscillates sideways with physical motors, and with Table 1's "
                                  "weak motors 0.003 makes it 23-29 % slow (1e-4: 1.2-1.7 %; "
                                  "docs/twin.md)", nonnegative)
    roller_damping: float = param(1e-5, "N m s/rad", "assumption: roller bearings",
                                  nonnegative)
    joint_armature: float = param(0.0, "kg m^2", "reflected rotor inertia of the arm motors "
                                  "(rotor inertia x 144^2); 0 = point masses only", nonnegative)
    motor_reaction: bool = param(True, "", "false: joint 1's motor reacts against the world, "
                                 "not the platform (a diagnostic, not physics: it removes the "
                                 "arm's yaw reaction that Eq. 12 leaves out)")
    timestep: float = param(0.001, "s", "MuJoCo step", positive)


#: The six-roller wheel of issue 4 (Fig. 7(b)'s six rollers, ellipsoids 36 mm across): the
#: twin of the golden files (tests/golden, written before issue 13). Its rolling radius dips
#: at every hand-over (worst slope 1.49 mm/rad, up to 0.08 N m of cogging under the static
#: wheel loads), which locks Table 1's weak motors (docs/twin.md).
ROLLERS6 = {"rollers": 6, "roller_radius": 0.018, "roller_half_length": 0.028,
            "roller_mass": 0.01}

#: ``ROLLERS6`` as scenario overrides (``omms.load(name, ROLLERS6_OVERRIDES)``): they give
#: the twin's model of before issue 13 exactly, the same MJCF text.
ROLLERS6_OVERRIDES = tuple(f"twin.{k}={v!r}" for k, v in ROLLERS6.items())


def mass_budget(robot: RobotParams, spec: TwinSpec, theta_d_rad) -> dict:
    """Masses (kg) and yaw inertias (kg m^2) of the twin's parts.

    The OMP (chassis, wheels and rollers) has Table 1's ``m`` and ``I``; the
    arm's yaw inertia about C at the desired posture is reported for reference.
    """
    pl, a = robot.platform, robot.arm
    wheel_total = 3 * (spec.wheel_mass + spec.rollers * spec.roller_mass)
    links = (a.m1, a.m2, a.m3)
    body = pl.m - wheel_total
    # Yaw inertia of the arm's point masses about C at the desired posture.
    th = np.asarray(theta_d_rad, dtype=float)
    lengths = (a.L1, a.L2, a.L3)
    angle, x, y, arm_I = 0.0, 0.0, 0.0, 0.0
    for i in range(3):
        angle += th[i]
        cx = x + 0.5 * lengths[i] * math.cos(angle)
        cy = y + 0.5 * lengths[i] * math.sin(angle)
        arm_I += links[i] * (cx * cx + cy * cy)
        x += lengths[i] * math.cos(angle)
        y += lengths[i] * math.sin(angle)
    wheel_I = wheel_total * pl.L ** 2
    body_I = pl.I - wheel_I
    return {"body": body, "wheels": wheel_total, "links": sum(links), "arm_yaw_inertia": arm_I,
            "wheel_yaw_inertia": wheel_I, "body_yaw_inertia": body_I,
            "total": pl.m + sum(links)}


def _f(v: float) -> str:
    return f"{v:.15g}"


def _half(c: float) -> float:
    """Half of the inertia ``c``, for the two others of a disc's diagonal: MuJoCo checks
    A + B >= C on the printed (15-digit) numbers, which rounding can break by 1e-16; then a
    hair more (the numbers of every case that passed are unchanged)."""
    h = c / 2
    if 2 * float(_f(h)) < float(_f(c)):
        h *= 1 + 1e-12
    return h


def rolling_radius_profile(r: float, spec: TwinSpec, samples: int = 400) -> np.ndarray:
    """Height of the wheel centre above a flat floor (m) as the wheel turns through one
    roller pitch (``samples`` equal steps of the wheel angle over ``2 pi / rollers`` rad,
    both ends included): the support of the roller ellipses in the downward direction, the
    wheel upright and rigid. For the roller wheel only (a capsule's is ``r`` throughout)."""
    n, rr, half = spec.rollers, spec.roller_radius, spec.roller_half_length
    rc = r - rr
    psi = 2 * math.pi * np.arange(n)[:, None] / n + np.linspace(0.0, 2 * math.pi / n,
                                                                samples)[None, :]
    # down = (0, -1): centre height, plus the ellipse's support along it
    h = -rc * np.sin(psi) + np.hypot(half * np.cos(psi), rr * np.sin(psi))
    return h.max(axis=0)


def profile_slope(r: float, spec: TwinSpec, samples: int = 20_000) -> float:
    """Worst slope of the rolling radius, ``max |dh/dphi|`` (m/rad) over a roller pitch.

    ``h(phi)`` is :func:`rolling_radius_profile`, the height of the wheel centre at wheel
    angle ``phi``; its steepest parts are the hand-overs from one roller to the next, where
    the profile has a kink. The slope is taken as finite differences over ``samples``
    steps: 20,000 resolve the kinks to 1 % (the six-roller wheel: 1.49e-3 m/rad; the
    default: 4.8e-6).
    """
    phi = np.linspace(0.0, 2 * math.pi / spec.rollers, samples)
    h = rolling_radius_profile(r, spec, samples)
    return float(np.max(np.abs(np.diff(h) / np.diff(phi))))


def cogging_torque(r: float, spec: TwinSpec, load: float) -> float:
    """Peak cogging torque (N m) of a roller wheel carrying ``load`` (N): turning the wheel
    by ``dphi`` lifts the load by ``h'(phi) dphi``, so a torque ``load * h'`` holds it back
    (rigid contact, quasi-static; :func:`profile_slope`). With the six-roller wheel and the
    twin's static wheel loads (20, 45 and 56 N) it is 0.03-0.08 N m, against 3.5e-3 N m per
    volt of a Table 1 motor at the rim (``alpha r``)."""
    return load * profile_slope(r, spec)


def _vec(*v) -> str:
    return " ".join(_f(x) for x in v)


def _path_geoms(points) -> list[str]:
    """Visual-only capsules along ``points`` (n x 2, m), just above the floor."""
    if points is None:
        return []
    pts = np.asarray(points, dtype=float)
    return [f'    <geom type="capsule" fromto="{_vec(a[0], a[1], 0.001, b[0], b[1], 0.001)}" '
            'size="0.003" contype="0" conaffinity="0" rgba="0.8 0.1 0.1 1"/>'
            for a, b in zip(pts[:-1], pts[1:])]


def build_mjcf(robot: RobotParams, spec: TwinSpec = TwinSpec(), start=(0.0, 0.0, 0.0),
               theta0=(math.pi / 4, math.pi / 2, -math.pi / 4),
               *, theta_d=(math.pi / 4, math.pi / 2, -math.pi / 4), fixed_base: bool = False,
               path_points=None, voltage_limit: float = 24.0,
               joint_torque_limit: float = 15.4, arm_locked: bool = False) -> str:
    """MJCF text of the twin. Its keyframe "start" puts the platform at
    ``start = (X_C, Y_C, Phi_C)`` (m, m, rad) and the joints at ``theta0`` (rad); load it
    with ``mujoco.mj_resetDataKeyframe(model, data, 0)``. ``fixed_base`` welds the
    platform to the world (for checks of the arm alone). ``path_points`` (n x 2, m),
    if given, are drawn on the floor as a visual-only line (for animations).
    ``voltage_limit`` (V) and ``joint_torque_limit`` (N m) are the actuators' control
    ranges (the loop clips its commands first, omms.model.actuators). ``arm_locked`` holds each
    arm joint at ``theta0`` by an equality constraint, so that the robot is one rigid body,
    as Eq. 12 takes it (for open-loop checks of the platform; the loop never sets it).

    Raises ConfigError (``twin.roller_radius``) if the rollers do not fit inside the wheel
    radius, and ValueError if the parameters leave no mass or yaw inertia for the platform
    body (the scenario refuses those first).
    """
    pl, a = robot.platform, robot.arm
    budget = mass_budget(robot, spec, theta_d)
    if budget["body"] <= 0.1 * pl.m:
        raise ValueError(f"wheels and arm leave {budget['body']:.3g} kg for the platform body")
    if budget["body_yaw_inertia"] <= 0.0:
        raise ValueError("the wheels alone exceed Table 1's yaw inertia "
                         f"({budget['wheel_yaw_inertia']:.3g} > {pl.I:.3g} kg m^2)")
    r, rr = pl.r, spec.roller_radius
    n = spec.rollers
    if spec.wheel_model == "rollers" and not rr < r:
        raise ConfigError("twin.roller_radius", f"{rr:g} m must be less than the wheel radius "
                          f"robot.platform.r = {r:g} m (the rollers' axes sit at r - "
                          "roller_radius from the hub)")
    # Rollers: ellipsoid centres at radius r - rr, semi-axes rr across and
    # roller_half_length along the roller's axis (see rolling_radius_profile).
    rc = r - rr
    half = spec.roller_half_length
    body_I = budget["body_yaw_inertia"]
    Ixy = max(_half(body_I), 1e-4)
    link_I = 1e-6
    X, Y, P = start
    # impratio 10 keeps the rollers from creeping; the capsule's nearly frictionless axle
    # direction makes that ratio ill-conditioned (it oscillates sideways), so 1 there.
    impratio = 10 if spec.wheel_model == "rollers" else 1
    out = ['<mujoco model="omms_twin">',
           '  <compiler angle="radian"/>',
           f'  <option timestep="{_f(spec.timestep)}" integrator="implicitfast" gravity="0 0 -9.8"'
           f' cone="elliptic" impratio="{impratio}"/>',
           '  <default>',
           '    <geom condim="3" solref="0.004 1" solimp="0.95 0.99 0.001"/>',
           '  </default>',
           '  <visual><headlight ambient="0.4 0.4 0.4" diffuse="0.6 0.6 0.6"/></visual>',
           '  <worldbody>',
           '    <light pos="0 0 4" dir="0 0 -1" directional="true"/>',
           f'    <geom name="floor" type="plane" size="10 10 0.1" friction="{_f(spec.floor_friction)} 0.005 0.0001" rgba="0.85 0.85 0.8 1"/>',
           *_path_geoms(path_points),
           f'    <body name="platform" pos="0 0 {_f(r)}">',
           '' if fixed_base else '      <freejoint name="base"/>',
           f'      <inertial pos="0 0 0" mass="{_f(budget["body"])}" diaginertia="{_vec(Ixy, Ixy, body_I)}"/>',
           f'      <geom name="chassis" type="cylinder" size="{_vec(0.8 * pl.L, 0.01)}" pos="0 0 0.03" contype="0" conaffinity="0" rgba="0.6 0.6 0.7 1"/>']
    for i in range(3):
        ai = 2 * math.pi * i / 3
        cx, cy = pl.L * math.cos(ai), pl.L * math.sin(ai)
        ax = (-math.cos(ai), -math.sin(ai), 0.0)   # towards C: +w drives along D_i
        # Wheel frame: its x axis along the axle.
        out.append(f'      <body name="wheel{i + 1}" pos="{_vec(cx, cy, 0)}" zaxis="{_vec(*ax)}">')
        out.append(f'        <joint name="wheel{i + 1}" type="hinge" axis="0 0 1"/>')
        # The capsule wheel carries its rollers' mass, so both models weigh the same.
        mw = spec.wheel_mass + (n * spec.roller_mass if spec.wheel_model == "capsule" else 0.0)
        Iw = 0.5 * mw * r * r
        out.append(f'        <inertial pos="0 0 0" mass="{_f(mw)}" diaginertia="{_vec(_half(Iw), _half(Iw), Iw)}"/>')
        out.append(f'        <geom type="cylinder" size="{_vec(0.7 * r, 0.008)}" contype="0" conaffinity="0" rgba="0.3 0.3 0.3 1"/>')
        if spec.wheel_model == "capsule":
            # The cheap model: one capsule of radius r along the axle. MuJoCo orients a
            # capsule-plane contact's first tangent along the capsule's axis, so a
            # <pair> friction of (axial_friction, floor_friction) leaves the wheel free
            # to slide along its axle, as the rollers let it.
            out.append(f'        <geom name="tire{i + 1}" type="capsule" size="{_vec(r, 5e-5)}" '
                       'contype="0" conaffinity="0" rgba="0.1 0.1 0.1 1"/>')
            out.append('      </body>')
            continue
        for k in range(n):
            psi = 2 * math.pi * k / n
            px, py = rc * math.cos(psi), rc * math.sin(psi)
            tx, ty = -math.sin(psi), math.cos(psi)   # roller axis: tangent to the rim
            Ir = 0.5 * spec.roller_mass * rr * rr
            out.append(f'        <body name="roller{i + 1}_{k + 1}" pos="{_vec(px, py, 0)}" zaxis="{_vec(tx, ty, 0)}">')
            out.append(f'          <joint name="roller{i + 1}_{k + 1}" type="hinge" axis="0 0 1" damping="{_f(spec.roller_damping)}"/>')
            out.append(f'          <inertial pos="0 0 0" mass="{_f(spec.roller_mass)}" diaginertia="{_vec(Ir, Ir, Ir)}"/>')
            # contype 2 / conaffinity 1: rollers touch the floor, never each other.
            out.append(f'          <geom type="ellipsoid" size="{_vec(rr, rr, half)}" contype="2" conaffinity="1" friction="{_f(spec.floor_friction)} 0.005 0.0001" rgba="0.1 0.1 0.1 1"/>')
            out.append('        </body>')
        out.append('      </body>')
    # The arm: link i's frame at its joint, x along the link.
    lengths = (a.L1, a.L2, a.L3)
    masses = (a.m1, a.m2, a.m3)
    # Links are built at theta = 0, so that the hinge angles are the joint angles;
    # the keyframe "start" sets theta0.
    out.append(f'      <body name="link1" pos="{_vec(0, 0, spec.arm_height)}">')
    for i in range(3):
        if i > 0:
            out.append(f'      <body name="link{i + 1}" pos="{_vec(lengths[i - 1], 0, 0)}">')
        out.append(f'        <joint name="joint{i + 1}" type="hinge" axis="0 0 1" armature="{_f(spec.joint_armature)}"/>')
        out.append(f'        <inertial pos="{_vec(lengths[i] / 2, 0, 0)}" mass="{_f(masses[i])}" diaginertia="{_vec(link_I, link_I, link_I)}"/>')
        out.append(f'        <geom type="capsule" fromto="{_vec(0, 0, 0, lengths[i], 0, 0)}" size="0.008" contype="0" conaffinity="0" mass="0" rgba="0.8 0.4 0.1 1"/>')
    out.append(f'        <site name="E" pos="{_vec(lengths[2], 0, 0)}" size="0.005"/>')
    out.extend(['      </body>'] * 3)
    out.append('    </body>')
    out.append('  </worldbody>')
    if arm_locked:
        out.append('  <equality>')
        for i in range(3):
            out.append(f'    <joint joint1="joint{i + 1}" polycoef="{_vec(theta0[i], 0, 0, 0, 0)}"/>')
        out.append('  </equality>')
    if spec.wheel_model == "capsule":
        out.append('  <contact>')
        for i in range(3):
            out.append(f'    <pair geom1="floor" geom2="tire{i + 1}" condim="3" friction="'
                       f'{_vec(spec.axial_friction, spec.floor_friction, 0.005, 0.0001, 0.0001)}"/>')
        out.append('  </contact>')
    out.append('  <actuator>')
    for i in range(3):
        out.append(f'    <general name="u{i + 1}" joint="wheel{i + 1}" gainprm="{_f(pl.alpha_eff * r)}" '
                   f'biastype="affine" biasprm="0 0 {_f(-pl.beta_eff * r * r)}" ctrllimited="true" '
                   f'ctrlrange="{_vec(-voltage_limit, voltage_limit)}"/>')
    for i in range(3):
        out.append(f'    <motor name="tau{i + 1}" joint="joint{i + 1}" ctrllimited="true" '
                   f'ctrlrange="{_vec(-joint_torque_limit, joint_torque_limit)}"/>')
    out.append('  </actuator>')
    # qpos in tree order: base (pos, quat), per wheel its hinge and rollers, then the arm.
    qpos = [] if fixed_base else [X, Y, r, math.cos(P / 2), 0.0, 0.0, math.sin(P / 2)]
    qpos += [0.0] * (3 * (1 + (n if spec.wheel_model == "rollers" else 0)))
    qpos += list(theta0)
    out.append('  <keyframe>')
    out.append(f'    <key name="start" qpos="{_vec(*qpos)}"/>')
    out.append('  </keyframe>')
    out.append('</mujoco>')
    return "\n".join(out) + "\n"
