"""The control laws as kernels: the paper's (Section 3) and the baselines.

=============  ====================================================================
module         content
=============  ====================================================================
sliding        the switching functions: sign (Eqs. 26, 40) and sat (Eq. 46)
kinematic      the kinematic controller KC, Eq. 21
ismc           the integral sliding-mode controller of the arm, Eqs. 22-26 and 44
dsmc           the differential sliding-mode controller of the platform, Eqs. 33-40, 45
observer       a disturbance observer for tau_1d and f_d (not in the paper)
paper          KC + ISMC + DSMC composed: the paper's law
baselines      the PID baseline
dispatch       the built-in law a run names (omms.kernels.records.Kind)
=============  ====================================================================
"""
