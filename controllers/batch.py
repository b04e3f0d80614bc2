"""The paper's 1 kHz controller vectorised over a batch of simulations, in numpy.

:class:`BatchHeliController` runs the control law of :class:`controllers.HeliController`
(section "Stability Analysis" and section "Experiment", shared/paper.tex) for ``nsim``
independent loops at once: every state and every setting is an ``(nsim,)`` array, so each
simulation may have its own gains, torque matrix, limits and options (one
:class:`controllers.HeliControllerConfig` per simulation). It is pure numpy: no MuJoCo, no I/O.

Bit-for-bit agreement with the scalar controller
------------------------------------------------
Every step is written as the same sequence of IEEE-754 double operations as
:meth:`controllers.HeliController.update`, in the same order (``-k1 * z1 - k2 * (...)`` etc.),
and numpy's element-wise ``+ - * /``, comparisons and ``where`` are exactly rounded, so a
simulation of the batch gives the same doubles as the scalar controller fed the same
measurements. The one function that is not exactly rounded is ``cos`` (gravity bias ``"cos"``
and tilt compensation): numpy's vectorised ``cos`` may differ from ``math.cos`` in the last
bit and may depend on an element's position in the array, so those two options evaluate
``math.cos`` per element. The cost is a Python call per simulation per step, only with those
options on.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from controllers.derivative_filter import DerivativeFilter
from controllers.helicopter import GRAVITY_BIAS_MODES, MIN_TILT_COS, HeliControllerConfig

__all__ = ["BatchHeliController"]


def _cos(x: np.ndarray | float) -> np.ndarray | float:
    """``math.cos`` element by element: the scalar controller's values to the bit."""
    if np.ndim(x) == 0:  # one reference for the whole batch
        return math.cos(float(x))
    return np.array([math.cos(v) for v in np.asarray(x).tolist()], dtype=float)


class BatchHeliController:
    """``nsim`` copies of :class:`controllers.HeliController`, stepped together.

    Parameters
    ----------
    configs : sequence of HeliControllerConfig
        One configuration per simulation (validated by the dataclass). All must share the
        control period ``dt``, s.

    Raises
    ------
    ValueError
        If ``configs`` is empty, holds something else than configs, or mixes periods.

    Notes
    -----
    One :meth:`update` is steps 1-5 of :class:`controllers.HeliController` per element:
    prefilter, Tustin derivative filter of the measured angles, the torques
    ``T_theta = -k1 z1 - k2 z3 - k3 z5 + T_bias`` and ``T_psi = -k4 z2 - k5 z4 - k6 z6``
    (section "Stability Analysis"), ``V = K^-1 T`` clamped to the limits, and
    back-calculation anti-windup with reset time ``Tt`` (section "Experiment"). The branches
    of the scalar code become masks (``np.where``); a branch that is not taken contributes
    exactly what the scalar code contributes (``x - 0.0 * y`` is ``x``), so the doubles agree.

    Angles are rad, rates rad/s, torques N m, voltages V; arrays are ``(nsim,)`` float64.

    References
    ----------
    Section "Stability Analysis" (control torques), Eq. (stateNL) (constant term C) and
    section "Experiment" (filter, anti-windup, limits), shared/paper.tex.

    Examples
    --------
    >>> from controllers.design import PAPER_TABLE_GAINS
    >>> cfg = HeliControllerConfig(gains=PAPER_TABLE_GAINS, dt=0.001,
    ...     torque_matrix=[[0.2, 0.0], [0.0, 0.1]], v_pitch_max=24.0, v_yaw_max=15.0,
    ...     gravity_torque=2.0)
    >>> ctl = BatchHeliController.from_config(cfg, nsim=3)
    >>> ctl.reset(np.zeros(3), np.zeros(3))
    >>> v_pitch, v_yaw = ctl.update(np.zeros(3), np.zeros(3), 0.0, np.array([0.0, 0.1, 0.2]))
    >>> np.round(v_pitch, 9).tolist()  # bias 2 N m / 0.2
    [10.0, 10.0, 10.0]
    >>> (np.round(v_yaw, 9) + 0.0).tolist()  # k5 * psi_d / 0.1
    [0.0, 2.5431, 5.0862]
    """

    def __init__(self, configs: Sequence[HeliControllerConfig]) -> None:
        configs = list(configs)
        if not configs:
            raise ValueError("configs: expected at least one HeliControllerConfig")
        for i, c in enumerate(configs):
            if not isinstance(c, HeliControllerConfig):
                raise ValueError(
                    f"configs[{i}]: expected a HeliControllerConfig, got {type(c).__name__}"
                )
        dts = {c.dt for c in configs}
        if len(dts) != 1:
            raise ValueError(f"configs: expected one control period dt for all, got {sorted(dts)}")
        self._configs = tuple(configs)
        self.dt: float = configs[0].dt
        self.nsim: int = len(configs)

        def col(values: Sequence[float]) -> np.ndarray:
            return np.array(values, dtype=float)

        g = [c.gains for c in configs]
        self._k1, self._k2, self._k3 = (
            col([x.k1 for x in g]),
            col([x.k2 for x in g]),
            col([x.k3 for x in g]),
        )
        self._k4, self._k5, self._k6 = (
            col([x.k4 for x in g]),
            col([x.k5 for x in g]),
            col([x.k6 for x in g]),
        )
        km = [c.torque_matrix for c in configs]
        self._kpp = col([k[0][0] for k in km])
        self._kpy = col([k[0][1] for k in km])
        self._kyp = col([k[1][0] for k in km])
        self._kyy = col([k[1][1] for k in km])
        det = self._kpp * self._kyy - self._kpy * self._kyp
        self._kinv_pp, self._kinv_py = self._kyy / det, -self._kpy / det
        self._kinv_yp, self._kinv_yy = -self._kyp / det, self._kpp / det
        self._vmax_p = col([c.v_pitch_max for c in configs])
        self._vmax_y = col([c.v_yaw_max for c in configs])
        self._mgl = col([c.gravity_torque for c in configs])
        # 1 / (k Tt) of the back-calculation; 0.0 disables it (Tt = inf) or the integrator.
        self._inv_k1tt = col([_inv_k_tt(c.gains.k1, c.reset_time) for c in configs])
        self._inv_k4tt = col([_inv_k_tt(c.gains.k4, c.reset_time) for c in configs])
        self._int_p = self._k1 != 0.0  # integrator on
        self._int_y = self._k4 != 0.0
        self._b = col([c.setpoint_weight for c in configs])
        self._a_ref_p = col([_prefilter_pole(c.pitch_prefilter_tau, c.dt) for c in configs])
        self._a_ref_y = col([_prefilter_pole(c.yaw_prefilter_tau, c.dt) for c in configs])
        mode = np.array([GRAVITY_BIAS_MODES.index(c.gravity_bias) for c in configs])
        self._bias_paper = mode == 0
        self._bias_cos = mode == 1
        self._any_cos = bool(self._bias_cos.any())
        self._tilt = np.array([c.compensate_tilt for c in configs])
        self._any_tilt = bool(self._tilt.any())
        # Filter coefficients from the scalar filter itself (one home for the Tustin formula).
        coef = [
            DerivativeFilter(c.dt, c.filter_cutoff, c.filter_damping).coefficients for c in configs
        ]
        self._g = col([num[0] for num, _ in coef])
        self._a1 = col([den[1] for _, den in coef])
        self._a2 = col([den[2] for _, den in coef])
        zero = np.zeros(self.nsim)
        self._s1p, self._s2p, self._s1y, self._s2y = zero.copy(), zero.copy(), zero.copy(), zero
        # Negated constants (negation is exact) and what holds for every simulation, so that
        # update() skips the masks and multiplications that would not change a bit.
        self._nk1, self._nk4 = -self._k1, -self._k4
        self._ng = -self._g
        self._nvmax_p, self._nvmax_y = -self._vmax_p, -self._vmax_y
        self._plain_p = not self._a_ref_p.any()  # no prefilter: r = the reference itself
        self._plain_y = not self._a_ref_y.any()
        self._weight_one = bool((self._b == 1.0).all())  # b r = r
        self._all_paper = bool(self._bias_paper.all())
        self._all_int = bool(self._int_p.all() and self._int_y.all())
        self.reset(np.zeros(self.nsim), np.zeros(self.nsim))

    @classmethod
    def from_config(cls, config: HeliControllerConfig, nsim: int) -> BatchHeliController:
        """``nsim`` simulations that share one configuration.

        Parameters
        ----------
        config : HeliControllerConfig
            The configuration of every simulation.
        nsim : int
            Number of simulations, >= 1.
        """
        if not isinstance(nsim, int | np.integer) or nsim < 1:
            raise ValueError(f"nsim: expected an integer >= 1, got {nsim!r}")
        return cls([config] * int(nsim))

    @property
    def configs(self) -> tuple[HeliControllerConfig, ...]:
        """The configuration of each simulation."""
        return self._configs

    def _vector(self, x: object, name: str) -> np.ndarray:
        arr = np.asarray(x, dtype=float)
        if arr.ndim == 0:
            return np.full(self.nsim, float(arr))
        if arr.shape != (self.nsim,):
            raise ValueError(f"{name}: expected shape ({self.nsim},) or a scalar, got {arr.shape}")
        return arr

    def reset(
        self,
        pitch: np.ndarray,
        yaw: np.ndarray,
        pitch_ref: np.ndarray | float | None = None,
        yaw_ref: np.ndarray | float | None = None,
    ) -> None:
        """Start over at the measured angles: zero integrals, filters at rest.

        Parameters
        ----------
        pitch, yaw : array_like, (nsim,) or scalar
            Measured angles, rad.
        pitch_ref, yaw_ref : array_like, optional
            Initial states of the reference prefilters, rad; the measured angles if omitted
            (as :meth:`controllers.HeliController.reset`).
        """
        pitch = self._vector(pitch, "pitch")
        yaw = self._vector(yaw, "yaw")
        # Steady state of the filter's transposed direct form II on a constant input.
        self._s1p = -self._g * pitch
        self._s2p = -self._g * pitch
        self._s1y = -self._g * yaw
        self._s2y = -self._g * yaw
        self._ref_p: np.ndarray | float = (
            pitch.copy() if pitch_ref is None else self._vector(pitch_ref, "pitch_ref")
        )
        self._ref_y: np.ndarray | float = (
            yaw.copy() if yaw_ref is None else self._vector(yaw_ref, "yaw_ref")
        )
        n = self.nsim
        self._z1 = np.zeros(n)
        self._z2 = np.zeros(n)
        self.pitch_rate = np.zeros(n)
        self.yaw_rate = np.zeros(n)
        self.pitch_torque = np.zeros(n)
        self.yaw_torque = np.zeros(n)
        self.pitch_saturated = np.zeros(n, dtype=bool)
        self.yaw_saturated = np.zeros(n, dtype=bool)

    def update(
        self,
        pitch: np.ndarray,
        yaw: np.ndarray,
        pitch_ref: np.ndarray | float,
        yaw_ref: np.ndarray | float,
    ) -> tuple[np.ndarray, np.ndarray]:
        """One control step of every simulation: angles (rad) in, voltages (V) out.

        Parameters
        ----------
        pitch, yaw : ndarray, (nsim,)
            Measured pitch ``theta`` and yaw ``psi``, rad.
        pitch_ref, yaw_ref : ndarray (nsim,) or float
            Desired ``theta_d`` and ``psi_d``, rad (before the prefilters).

        Returns
        -------
        tuple of ndarray
            ``(v_pitch, v_yaw)``, V, each ``(nsim,)``, within each simulation's limits.
        """
        # Where every simulation takes the same branch the mask is skipped, and an operation
        # that cannot change a bit (1.0 * r, x - 0.0 * y) is left out; the doubles are the
        # general path's (tests/controllers/test_batch.py holds them to the scalar ones).
        # 1. Reference prefilters (a = 0.0: r = 0.0 * r_prev + 1.0 * ref = ref).
        if self._plain_p:
            r_p = pitch_ref
        else:
            a = self._a_ref_p
            r_p = a * self._ref_p + (1.0 - a) * pitch_ref
        if self._plain_y:
            r_y = yaw_ref
        else:
            a = self._a_ref_y
            r_y = a * self._ref_y + (1.0 - a) * yaw_ref
        self._ref_p = r_p
        self._ref_y = r_y
        # 2. Rates z5, z6: Tustin derivative filter (controllers.derivative_filter).
        rate_p, self._s1p, self._s2p = self._rate(pitch, self._s1p, self._s2p)
        rate_y, self._s1y, self._s2y = self._rate(yaw, self._s1y, self._s2y)
        # 3. Torques T_theta = -k1 z1 - k2 z3 - k3 z5, T_psi = -k4 z2 - k5 z4 - k6 z6.
        if self._weight_one:
            e_p = pitch - r_p  # z3 with b = 1, also the integrand of z1
            e_y = yaw - r_y
            w_p, w_y = e_p, e_y
        else:
            b = self._b
            e_p, e_y = pitch - r_p, yaw - r_y
            w_p, w_y = pitch - b * r_p, yaw - b * r_y
        t_p = self._nk1 * self._z1
        t_p -= self._k2 * w_p
        t_p -= self._k3 * rate_p
        t_y = self._nk4 * self._z2
        t_y -= self._k5 * w_y
        t_y -= self._k6 * rate_y
        # Gravity bias, Eq. (stateNL): m g l (1 - theta_d^2 / 2), or m g l cos(theta_d).
        if self._all_paper:
            t_p += self._mgl * (1.0 - 0.5 * r_p * r_p)
        else:
            bias = np.where(self._bias_paper, self._mgl * (1.0 - 0.5 * r_p * r_p), 0.0)
            if self._any_cos:
                bias = np.where(self._bias_cos, self._mgl * _cos(r_p), bias)
            t_p = np.where(self._bias_paper | self._bias_cos, t_p + bias, t_p)
        if self._any_tilt:
            tilt = np.where(self._tilt, np.maximum(_cos(pitch), MIN_TILT_COS), 1.0)
            t_y = np.where(self._tilt, t_y / tilt, t_y)
        else:
            tilt = None
        # 4. Decoupling V = K^-1 T and saturation.
        v_p = self._kinv_pp * t_p
        v_p += self._kinv_py * t_y
        v_y = self._kinv_yp * t_p
        v_y += self._kinv_yy * t_y
        sat_p = v_p > self._vmax_p
        sat_p |= v_p < self._nvmax_p
        sat_y = v_y > self._vmax_y
        sat_y |= v_y < self._nvmax_y
        vs_p = np.maximum(v_p, self._nvmax_p, out=v_p)
        np.minimum(vs_p, self._vmax_p, out=vs_p)
        vs_y = np.maximum(v_y, self._nvmax_y, out=v_y)
        np.minimum(vs_y, self._vmax_y, out=vs_y)
        # 5. Back-calculation anti-windup on the torques of the applied voltages.
        sat = sat_p | sat_y
        dt = self.dt
        if sat.any():
            dt_p = np.where(sat, self._kpp * vs_p + self._kpy * vs_y - t_p, 0.0)
            dt_y = self._kyp * vs_p + self._kyy * vs_y - t_y
            if tilt is not None:
                dt_y = np.where(self._tilt, dt_y * tilt, dt_y)
            dt_y = np.where(sat, dt_y, 0.0)
            u_p = e_p - dt_p * self._inv_k1tt
            u_y = e_y - dt_y * self._inv_k4tt
        else:  # no back-calculation anywhere: e - 0.0 * c is e
            u_p, u_y = e_p, e_y
        if self._all_int:
            self._z1 = self._z1 + dt * u_p
            self._z2 = self._z2 + dt * u_y
        else:
            self._z1 = np.where(self._int_p, self._z1 + dt * u_p, self._z1)
            self._z2 = np.where(self._int_y, self._z2 + dt * u_y, self._z2)
        self.pitch_rate = rate_p
        self.yaw_rate = rate_y
        self.pitch_torque = t_p
        self.yaw_torque = t_y
        self.pitch_saturated = sat_p
        self.yaw_saturated = sat_y
        return vs_p, vs_y

    def _rate(
        self, x: np.ndarray, s1: np.ndarray, s2: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """One step of the derivative filter's transposed direct form II: rate, new states.

        ``rate = g x + s1``, ``s1' = s2 - a1 rate``, ``s2' = -g x - a2 rate``, in the order of
        :meth:`controllers.DerivativeFilter.update`.
        """
        rate = self._g * x
        rate += s1
        s1 = self._a1 * rate
        np.subtract(s2, s1, out=s1)
        s2 = self._ng * x
        s2 -= self._a2 * rate
        return rate, s1, s2

    @property
    def pitch_integral(self) -> np.ndarray:
        """Integral states ``z1 = int(theta - theta_d)``, rad s, (nsim,)."""
        return self._z1

    @property
    def yaw_integral(self) -> np.ndarray:
        """Integral states ``z2 = int(psi - psi_d)``, rad s, (nsim,)."""
        return self._z2

    @property
    def pitch_reference(self) -> np.ndarray:
        """Last (prefiltered) pitch references, rad, (nsim,)."""
        return self._vector(self._ref_p, "pitch_ref")

    @property
    def yaw_reference(self) -> np.ndarray:
        """Last (prefiltered) yaw references, rad, (nsim,)."""
        return self._vector(self._ref_y, "yaw_ref")


def _inv_k_tt(k: float, reset_time: float) -> float:
    """``1 / (k Tt)`` of the back-calculation, 0.0 when the integrator or anti-windup is off."""
    return 0.0 if (k == 0.0 or math.isinf(reset_time)) else 1.0 / (k * reset_time)


def _prefilter_pole(tau: float | None, dt: float) -> float:
    """Discrete pole ``exp(-dt / tau)`` of the first-order prefilter; 0.0 when ``tau`` is None."""
    return 0.0 if tau is None else math.exp(-dt / tau)
