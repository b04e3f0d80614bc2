"""The paper's PID controller for the 2 DOF helicopter as it runs on the rig at 1 kHz.

Section "Stability Analysis", shared/paper.tex::

    T_theta = -k1 z1 - k2 z3 - k3 z5,   T_psi = -k4 z2 - k5 z4 - k6 z6
    z1 = int(theta - theta_d), z3 = theta - theta_d, z5 = theta'    (z2, z4, z6 for psi)

and section "Experiment": derivatives from a second-order low-pass filter (damping 0.85,
cut-off 40 pi rad/s), back-calculation anti-windup with a 1 s reset time, voltages limited
to +/-24 V (pitch) and +/-15 V (yaw). Around the paper's law this module adds, each
documented where it is done: a gravity bias that cancels the constant term C of
Eq. (stateNL); the decoupling of the motor cross-torques (``T = K V`` solved for ``V``);
set-point weighting of the proportional term; optional first-order reference prefilters;
optional division of the yaw torque by ``cos(theta)``.

Everything in :meth:`HeliController.update` is scalar Python float arithmetic on attributes
set in ``__init__`` (no numpy, no containers except the returned tuple), so the same object
runs in the twin and in a real-time rig loop.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

from controllers._checks import positive, real
from controllers.derivative_filter import (
    DEFAULT_CUTOFF_RAD_S,
    DEFAULT_DAMPING,
    DerivativeFilter,
)
from controllers.design import HeliGains

__all__ = ["GRAVITY_BIAS_MODES", "MIN_TILT_COS", "HeliController", "HeliControllerConfig"]

GravityBias = Literal["paper", "cos", "none"]
GRAVITY_BIAS_MODES: tuple[str, ...] = ("paper", "cos", "none")
MIN_TILT_COS = 0.2  # lower clamp of cos(theta) in the yaw tilt compensation, dimensionless
_SINGULAR_RTOL = 1e-9  # |det K| below this times |K|^2 counts as singular


@dataclass(frozen=True)
class HeliControllerConfig:
    """Settings of :class:`HeliController`; rig numbers are passed in, never defaulted.

    Parameters
    ----------
    gains : HeliGains
        k1..k6 (torque gains, SI units), e.g. from :func:`controllers.helicopter_gains`.
    dt : float
        Control period, s (0.001 on the rig).
    torque_matrix : 2x2 sequence of float
        ``K = [[K_pp, K_py], [K_yp, K_yy]]``, N m/V, with ``[T_pitch, T_yaw] = K [V_p, V_y]``.
        Must be non-singular.
    v_pitch_max, v_yaw_max : float
        Symmetric voltage limits, V, > 0 (24 V and 15 V on the rig).
    gravity_torque : float
        ``m g l``, N m, >= 0: scale of the gravity bias.
    reset_time : float, default 1.0
        Back-calculation reset time ``Tt``, s, > 0; ``math.inf`` disables anti-windup.
    filter_damping : float, default 0.85
        Damping ratio of the derivative filter.
    filter_cutoff : float, default 40 pi
        Cut-off of the derivative filter, rad/s.
    setpoint_weight : float, default 1.0
        Weight ``b`` of the reference in the proportional term, ``z3 = theta - b theta_d``;
        1.0 is the paper's law, 0.0 is I-PD (no proportional kick on a reference step).
    pitch_prefilter_tau, yaw_prefilter_tau : float or None, default None
        Time constant of a first-order reference prefilter, s, or None for none.
    gravity_bias : {"paper", "cos", "none"}, default "paper"
        Torque added to pitch: ``m g l (1 - theta_d^2 / 2)`` (cancels C of Eq. (stateNL)),
        ``m g l cos(theta_d)``, or nothing.
    compensate_tilt : bool, default False
        Divide the yaw torque by ``max(cos(theta), 0.2)`` with the measured pitch. Beyond
        the paper: the yaw authority of the rigid body falls with ``cos(theta)``.

    Raises
    ------
    ValueError
        If a field is out of range; the message names the field.
    """

    gains: HeliGains
    dt: float
    torque_matrix: Sequence[Sequence[float]]
    v_pitch_max: float
    v_yaw_max: float
    gravity_torque: float
    reset_time: float = 1.0
    filter_damping: float = DEFAULT_DAMPING
    filter_cutoff: float = DEFAULT_CUTOFF_RAD_S
    setpoint_weight: float = 1.0
    pitch_prefilter_tau: float | None = None
    yaw_prefilter_tau: float | None = None
    gravity_bias: GravityBias = "paper"
    compensate_tilt: bool = False

    def __post_init__(self) -> None:
        if not isinstance(self.gains, HeliGains):
            raise ValueError(f"gains: expected a HeliGains, got {type(self.gains).__name__}")
        set_ = object.__setattr__
        set_(self, "dt", positive(self.dt, "dt", "s"))
        try:
            rows = [[float(v) for v in row] for row in self.torque_matrix]
        except (TypeError, ValueError):
            raise ValueError("torque_matrix: expected a 2x2 matrix of real numbers") from None
        if len(rows) != 2 or any(len(r) != 2 for r in rows):
            raise ValueError("torque_matrix: expected a 2x2 matrix [[K_pp, K_py], [K_yp, K_yy]]")
        if not all(math.isfinite(v) for r in rows for v in r):
            raise ValueError("torque_matrix: expected finite values")
        (kpp, kpy), (kyp, kyy) = rows
        det = kpp * kyy - kpy * kyp
        if abs(det) <= _SINGULAR_RTOL * (kpp * kpp + kpy * kpy + kyp * kyp + kyy * kyy):
            raise ValueError("torque_matrix: expected a non-singular matrix (det K = 0)")
        set_(self, "torque_matrix", ((kpp, kpy), (kyp, kyy)))
        set_(self, "v_pitch_max", positive(self.v_pitch_max, "v_pitch_max", "V"))
        set_(self, "v_yaw_max", positive(self.v_yaw_max, "v_yaw_max", "V"))
        mgl = real(self.gravity_torque, "gravity_torque")
        if not (math.isfinite(mgl) and mgl >= 0.0):
            raise ValueError(f"gravity_torque: expected m g l >= 0 N m, got {mgl!r}")
        set_(self, "gravity_torque", mgl)
        tt = real(self.reset_time, "reset_time")
        if not tt > 0.0:
            raise ValueError(f"reset_time: expected Tt > 0 s (inf disables), got {tt!r}")
        set_(self, "reset_time", tt)
        set_(self, "filter_damping", positive(self.filter_damping, "filter_damping", ""))
        set_(self, "filter_cutoff", positive(self.filter_cutoff, "filter_cutoff", "rad/s"))
        if self.filter_cutoff >= math.pi / self.dt:
            raise ValueError(
                f"filter_cutoff: expected a cut-off below pi/dt = {math.pi / self.dt:.6g} rad/s,"
                f" got {self.filter_cutoff!r}"
            )
        b = real(self.setpoint_weight, "setpoint_weight")
        if not 0.0 <= b <= 1.0:
            raise ValueError(f"setpoint_weight: expected b in [0, 1], got {b!r}")
        set_(self, "setpoint_weight", b)
        for name in ("pitch_prefilter_tau", "yaw_prefilter_tau"):
            tau = getattr(self, name)
            if tau is not None:
                set_(self, name, positive(tau, name, "s (or None)"))
        if self.gravity_bias not in GRAVITY_BIAS_MODES:
            raise ValueError(
                f"gravity_bias: expected one of {', '.join(GRAVITY_BIAS_MODES)},"
                f" got {self.gravity_bias!r}"
            )
        if not isinstance(self.compensate_tilt, bool):
            raise ValueError(f"compensate_tilt: expected a bool, got {self.compensate_tilt!r}")


class HeliController:
    """Discrete PID of the paper with bias, decoupling, saturation and anti-windup.

    Parameters
    ----------
    config : HeliControllerConfig
        Gains, period, torque matrix, limits and options.

    Attributes
    ----------
    pitch_torque, yaw_torque : float
        Last unsaturated torque commands, N m (pitch with its bias, yaw after the tilt
        compensation). Plain attributes, like :class:`controllers.BatchHeliController`'s,
        because a 1 kHz loop logs them every period (a property costs a function call);
        read them, never write them.
    pitch_rate, yaw_rate : float
        Last filtered rates ``z5``, ``z6``, rad/s.

    Notes
    -----
    One call of :meth:`update` at sample k, per axis (pitch shown; yaw has no bias):

    1. reference ``r`` through the optional prefilter (exact ZOH first order:
       ``r_f <- a r_f + (1 - a) r``, ``a = exp(-dt / tau)``);
    2. rate ``z5`` = derivative filter of the MEASURED angle
       (:class:`controllers.DerivativeFilter`);
    3. ``T = -k1 z1 - k2 (theta - b r_f) - k3 z5 + T_bias`` with ``z1`` the integral of
       ``theta - r_f`` up to sample k-1 (forward Euler) and ``T_bias`` one of the
       gravity-bias modes; yaw optionally divided by ``max(cos(theta), 0.2)``;
    4. ``V = K^-1 T`` (decouples the cross-torques), clamped to the limits;
    5. back-calculation: ``T_sat = K V_sat`` and, with ``I = -k1 z1`` the integral action,
       ``dI/dt = -k1 (theta - r_f) + (T_sat - T) / Tt``, i.e.
       ``z1 <- z1 + dt ((theta - r_f) - (T_sat - T) / (k1 Tt))``. With ``k1 = 0`` the
       integrator is off. For yaw with tilt compensation the torque difference is taken
       back to controller units (times the cos factor).

    Angles are rad, rates rad/s, torques N m, voltages V. Call :meth:`reset` with the
    measured angles before the first :meth:`update`; the constructor resets at 0 rad.

    References
    ----------
    Section "Stability Analysis" (control torques), Eq. (stateNL) (constant term C) and
    section "Experiment" (filter, anti-windup, limits), shared/paper.tex.

    Examples
    --------
    Rig numbers come from the model; these are placeholders:

    >>> from controllers.design import PAPER_TABLE_GAINS
    >>> cfg = HeliControllerConfig(gains=PAPER_TABLE_GAINS, dt=0.001,
    ...     torque_matrix=[[0.2, 0.0], [0.0, 0.1]], v_pitch_max=24.0, v_yaw_max=15.0,
    ...     gravity_torque=2.0)
    >>> ctl = HeliController(cfg)
    >>> ctl.reset(pitch=0.0, yaw=0.0)
    >>> v_pitch, v_yaw = ctl.update(0.0, 0.0, 0.0, 0.1)
    >>> round(v_pitch, 9), round(v_yaw, 9)  # bias 2 N m / 0.2; k5 * 0.1 / 0.1
    (10.0, 2.5431)
    """

    __slots__ = (
        "_a_ref_p",
        "_a_ref_y",
        "_b",
        "_bias_mode",
        "_config",
        "_dt",
        "_fa1",
        "_fa2",
        "_fg",
        "_fp1",
        "_fp2",
        "_fy1",
        "_fy2",
        "_inv_k1tt",
        "_inv_k4tt",
        "_k1",
        "_k2",
        "_k3",
        "_k4",
        "_k5",
        "_k6",
        "_kinv_pp",
        "_kinv_py",
        "_kinv_yp",
        "_kinv_yy",
        "_kpp",
        "_kpy",
        "_kyp",
        "_kyy",
        "_mgl",
        "_ref_p",
        "_ref_y",
        "_sat_p",
        "_sat_y",
        "_tilt",
        "_vmax_p",
        "_vmax_y",
        "_z1",
        "_z2",
        "pitch_rate",
        "pitch_torque",
        "yaw_rate",
        "yaw_torque",
    )

    def __init__(self, config: HeliControllerConfig) -> None:
        if not isinstance(config, HeliControllerConfig):
            raise ValueError(
                f"config: expected a HeliControllerConfig, got {type(config).__name__}"
            )
        self._config = config
        g = config.gains
        self._k1, self._k2, self._k3 = g.k1, g.k2, g.k3
        self._k4, self._k5, self._k6 = g.k4, g.k5, g.k6
        self._dt = config.dt
        (kpp, kpy), (kyp, kyy) = config.torque_matrix
        self._kpp, self._kpy, self._kyp, self._kyy = kpp, kpy, kyp, kyy
        det = kpp * kyy - kpy * kyp
        self._kinv_pp, self._kinv_py = kyy / det, -kpy / det
        self._kinv_yp, self._kinv_yy = -kyp / det, kpp / det
        self._vmax_p = config.v_pitch_max
        self._vmax_y = config.v_yaw_max
        self._mgl = config.gravity_torque
        # 1 / (k Tt) of the back-calculation; 0.0 disables it (Tt = inf) or the integrator.
        tt = config.reset_time
        self._inv_k1tt = 0.0 if (g.k1 == 0.0 or math.isinf(tt)) else 1.0 / (g.k1 * tt)
        self._inv_k4tt = 0.0 if (g.k4 == 0.0 or math.isinf(tt)) else 1.0 / (g.k4 * tt)
        self._b = config.setpoint_weight
        self._a_ref_p = _prefilter_pole(config.pitch_prefilter_tau, config.dt)
        self._a_ref_y = _prefilter_pole(config.yaw_prefilter_tau, config.dt)
        self._bias_mode = GRAVITY_BIAS_MODES.index(config.gravity_bias)  # 0 paper, 1 cos, 2 none
        self._tilt = config.compensate_tilt
        # The derivative filter's biquad (DerivativeFilter, one for both axes), written out in
        # update(): two method calls would cost a fifth of it. A test holds the two equal.
        (self._fg, _, _), (_, self._fa1, self._fa2) = DerivativeFilter(
            config.dt, config.filter_cutoff, config.filter_damping
        ).coefficients
        self.reset(0.0, 0.0)

    @property
    def config(self) -> HeliControllerConfig:
        """The configuration the controller was built with."""
        return self._config

    def reset(
        self,
        pitch: float,
        yaw: float,
        pitch_ref: float | None = None,
        yaw_ref: float | None = None,
    ) -> None:
        """Start over at the measured angles: zero integrals, filters at rest.

        Parameters
        ----------
        pitch, yaw : float
            Measured angles, rad; the derivative filters are put at rest on them (rates 0).
        pitch_ref, yaw_ref : float, optional
            Initial state of the reference prefilters, rad. When omitted the prefilter
            starts at the measured angle, so a prefiltered reference moves smoothly from
            where the helicopter is.
        """
        pitch = float(pitch)
        yaw = float(yaw)
        # DerivativeFilter.reset: the filter at rest on a constant input (output 0).
        self._fp1 = self._fp2 = -self._fg * pitch
        self._fy1 = self._fy2 = -self._fg * yaw
        self._ref_p = pitch if pitch_ref is None else float(pitch_ref)
        self._ref_y = yaw if yaw_ref is None else float(yaw_ref)
        self._z1 = 0.0
        self._z2 = 0.0
        self.pitch_rate = 0.0
        self.yaw_rate = 0.0
        self.pitch_torque = 0.0
        self.yaw_torque = 0.0
        self._sat_p = False
        self._sat_y = False

    def update(
        self, pitch: float, yaw: float, pitch_ref: float, yaw_ref: float
    ) -> tuple[float, float]:
        """One control step: measured angles and references (rad) in, voltages (V) out.

        Parameters
        ----------
        pitch, yaw : float
            Measured pitch ``theta`` and yaw ``psi``, rad.
        pitch_ref, yaw_ref : float
            Desired ``theta_d`` and ``psi_d``, rad (before the optional prefilters).

        Returns
        -------
        tuple of float
            ``(v_pitch, v_yaw)``, V, within the limits.
        """
        pitch = float(pitch)  # numpy scalars in, Python float arithmetic from here on
        yaw = float(yaw)
        # 1. Reference prefilters (a = 0.0 passes the reference through unchanged).
        a = self._a_ref_p
        r_p = a * self._ref_p + (1.0 - a) * float(pitch_ref)
        a = self._a_ref_y
        r_y = a * self._ref_y + (1.0 - a) * float(yaw_ref)
        self._ref_p = r_p
        self._ref_y = r_y
        # 2. Rates z5, z6 from the measured angles.
        #    (DerivativeFilter.update on each axis, transposed direct form II).
        g, a1, a2 = self._fg, self._fa1, self._fa2
        rate_p = g * pitch + self._fp1
        self._fp1 = self._fp2 - a1 * rate_p
        self._fp2 = -g * pitch - a2 * rate_p
        rate_y = g * yaw + self._fy1
        self._fy1 = self._fy2 - a1 * rate_y
        self._fy2 = -g * yaw - a2 * rate_y
        # 3. Torques T_theta = -k1 z1 - k2 z3 - k3 z5, T_psi = -k4 z2 - k5 z4 - k6 z6.
        b = self._b
        t_p = -self._k1 * self._z1 - self._k2 * (pitch - b * r_p) - self._k3 * rate_p
        t_y = -self._k4 * self._z2 - self._k5 * (yaw - b * r_y) - self._k6 * rate_y
        mode = self._bias_mode
        if mode == 0:  # cancels C of Eq. (stateNL): m g l (1 - theta_d^2 / 2)
            t_p += self._mgl * (1.0 - 0.5 * r_p * r_p)
        elif mode == 1:
            t_p += self._mgl * math.cos(r_p)
        tilt = 1.0
        if self._tilt:
            tilt = math.cos(pitch)
            if tilt < MIN_TILT_COS:
                tilt = MIN_TILT_COS
            t_y = t_y / tilt
        # 4. Decoupling V = K^-1 T and saturation.
        v_p = self._kinv_pp * t_p + self._kinv_py * t_y
        v_y = self._kinv_yp * t_p + self._kinv_yy * t_y
        vmax = self._vmax_p
        sat_p = True
        if v_p > vmax:
            vs_p = vmax
        elif v_p < -vmax:
            vs_p = -vmax
        else:
            vs_p = v_p
            sat_p = False
        vmax = self._vmax_y
        sat_y = True
        if v_y > vmax:
            vs_y = vmax
        elif v_y < -vmax:
            vs_y = -vmax
        else:
            vs_y = v_y
            sat_y = False
        # 5. Back-calculation anti-windup on the torques of the applied voltages.
        dt = self._dt
        if sat_p or sat_y:
            dt_p = self._kpp * vs_p + self._kpy * vs_y - t_p
            dt_y = (self._kyp * vs_p + self._kyy * vs_y - t_y) * tilt
        else:
            dt_p = 0.0
            dt_y = 0.0
        if self._k1 != 0.0:
            self._z1 += dt * ((pitch - r_p) - dt_p * self._inv_k1tt)
        if self._k4 != 0.0:
            self._z2 += dt * ((yaw - r_y) - dt_y * self._inv_k4tt)
        self.pitch_rate = rate_p
        self.yaw_rate = rate_y
        self.pitch_torque = t_p
        self.yaw_torque = t_y
        self._sat_p = sat_p
        self._sat_y = sat_y
        return vs_p, vs_y

    @property
    def pitch_integral(self) -> float:
        """Integral state ``z1 = int(theta - theta_d)``, rad s (used at the next step)."""
        return self._z1

    @property
    def yaw_integral(self) -> float:
        """Integral state ``z2 = int(psi - psi_d)``, rad s (used at the next step)."""
        return self._z2

    @property
    def pitch_reference(self) -> float:
        """Last (prefiltered) pitch reference used by the loop, rad."""
        return self._ref_p

    @property
    def yaw_reference(self) -> float:
        """Last (prefiltered) yaw reference used by the loop, rad."""
        return self._ref_y

    @property
    def pitch_saturated(self) -> bool:
        """True when the last pitch voltage was clamped."""
        return self._sat_p

    @property
    def yaw_saturated(self) -> bool:
        """True when the last yaw voltage was clamped."""
        return self._sat_y


def _prefilter_pole(tau: float | None, dt: float) -> float:
    """Discrete pole ``exp(-dt / tau)`` of the first-order prefilter; 0.0 when ``tau`` is None."""
    return 0.0 if tau is None else math.exp(-dt / tau)
