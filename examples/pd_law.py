"""A PD law on the omms contract (docs/controllers.md): the arm held at its desired posture,
the platform carrying the end-effector along the path.

    omms run paper --set controller.law=examples/pd_law.py:PDLaw
"""
from omms.kernels.arm import joint_trig, mass_matrix
from omms.kernels.endeffector import platform_pose_for, wrap_angle
from omms.kernels.platform import wheel_directions, wheel_matrix_inverse


class PDLaw:
    w_platform, w_arm = 20.0, 30.0   # closed-loop bandwidths, rad/s (critically damped)

    def reset(self, model, dt):
        self.robot, self.theta_d = model.robot, model.theta_d

    def step(self, t, y, ref):
        rb, w, wa = self.robot, self.w_platform, self.w_arm
        goal = platform_pose_for(ref.q_R, self.theta_d, rb.L1, rb.L2, rb.L3)  # C that puts E on R
        e = (goal[0] - y.q_WC[0], goal[1] - y.q_WC[1], wrap_angle(goal[2] - y.q_WC[2]))
        mass = (rb.m, rb.m, rb.I)
        damping = (1.5 * rb.beta, 1.5 * rb.beta, 3.0 * rb.beta * rb.L ** 2)   # V of Eq. 13
        F = [mass[i] * (w * w * e[i] + 2 * w * (ref.V_R[i] - y.dq_WC[i])) + damping[i] * y.dq_WC[i]
             for i in range(3)]                                              # N, N, N m in W
        H = wheel_matrix_inverse(*wheel_directions(y.q_WC[2]), rb.L)
        u = [(H[i] * F[0] + H[3 + i] * F[1] + H[6 + i] * F[2]) / rb.alpha for i in range(3)]
        acc = [wa * wa * (self.theta_d[i] - y.theta[i]) - 2 * wa * y.dtheta[i] for i in range(3)]
        M = mass_matrix(joint_trig(y.theta), rb.m1, rb.m2, rb.m3, rb.L1, rb.L2, rb.L3, rb.printed)
        tau = [M[3 * i] * acc[0] + M[3 * i + 1] * acc[1] + M[3 * i + 2] * acc[2]
               for i in range(3)]                                            # M1 (Eq. 18) x acc
        return (*tau, *u)                                                    # N m x 3, V x 3
