"""SEA plant simulator (ROS-free): motor, spring, transmission, environment, encoders.

Convention (same as ``sea_vsic_ros.core.controller``): every quantity is at the OUTPUT
(pedal) side. ``th_m`` = motor angle / n, ``tau_m`` = n * motor torque, ``J`` = n^2 J_motor,
``B`` = n^2 B_motor (``SystemConfig.output_side()``). Encoder counts per revolution are
given at their own shaft (motor encoder on the motor, so its resolution at the output is
2 pi / (counts * n)).

Integration: the linear part (motor inertia/damping, spring, linear environment) is
integrated EXACTLY with the matrix exponential (``sea_vsic_ros.core.plant_model.zoh`` /
``foh``) over ``substeps`` sub-steps per control period; the command is held (ZOH) over
the period, a motion source's th_e is linear (FOH) over each sub-step. Coulomb friction
is evaluated at the start of every sub-step and held over it (with stiction: a motor at
rest stays at rest while the net torque is below the friction level); this part is not
exact and needs enough sub-steps. Actuator torque saturation clips the held command.

Velocity mode: ``step(w_ref)``; a drive model closes its own velocity loop at
``drive_rate_hz`` (one drive tick per sub-step) with the motion-controller gains
discretised by the same ``core.discrete`` functions at the drive period, a velocity
estimate from its (quantised) motor encoder, torque saturation and anti-windup.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sea_vsic_ros.config import (ConfigError, MotionControllerParams, SystemConfig,
                                 output_side_value)
from sea_vsic_ros.core.blocks import DiscreteFilter
from sea_vsic_ros.core.discrete import motion_controller, velocity_estimate
from sea_vsic_ros.core.plant_model import check_sampled_stability, foh, motor_matrices, zoh

from .environments import Environment, LinearEnvironment, MotionSource

__all__ = ['PlantOptions', 'Measurement', 'PlantSimulator', 'coupled_model']


@dataclass(frozen=True)
class PlantOptions:
    """Simulator options (flat names ``sim.*``). Output side unless stated."""

    substeps: int = 10                      # sub-steps per control period
    coulomb_friction: float = 0.0           # Fc [Nm, output side]
    stiction_velocity: float = 1e-6         # |w_m| below which the motor may stick [rad/s]
    torque_limit: float = math.inf          # actuator saturation [Nm, output side]
    end_effector_inertia: float = 0.0       # pedal's own inertia Je [kg m^2]
    motor_counts_per_rev: int = 0           # motor encoder, at the motor shaft; 0 = ideal
    end_effector_counts_per_rev: int = 0    # pedal encoder; 0 = ideal
    motor_noise_std: float = 0.0            # position noise [rad, output side]
    end_effector_noise_std: float = 0.0     # position noise [rad]
    drive_rate_hz: float = 10000.0          # velocity-mode drive loop rate (multiple of loop)
    drive_kp: float | None = None           # drive velocity P [Nms/rad motor side]; None = Pm
    drive_ki: float | None = None           # drive velocity I [Nm/rad motor side]; None = Im
    drive_velocity_cutoff: float = 0.0      # drive's velocity filter [rad/s], 0 = none

    def __post_init__(self):
        if not isinstance(self.substeps, int) or isinstance(self.substeps, bool) \
                or self.substeps < 1:
            raise ConfigError(f'sim.substeps: must be an integer >= 1, got {self.substeps!r}')
        for k in ('coulomb_friction', 'end_effector_inertia', 'motor_noise_std',
                  'end_effector_noise_std', 'drive_velocity_cutoff'):
            v = getattr(self, k)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise ConfigError(f'sim.{k}: must be finite and >= 0, got {v!r}')
        for k in ('stiction_velocity', 'drive_rate_hz'):
            v = getattr(self, k)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ConfigError(f'sim.{k}: must be finite and > 0, got {v!r}')
        if not (isinstance(self.torque_limit, (int, float)) and self.torque_limit > 0):
            raise ConfigError(f'sim.torque_limit: must be > 0, got {self.torque_limit!r}')
        for k in ('motor_counts_per_rev', 'end_effector_counts_per_rev'):
            v = getattr(self, k)
            if not isinstance(v, int) or isinstance(v, bool) or v < 0:
                raise ConfigError(f'sim.{k}: must be an integer >= 0, got {v!r}')
        for k in ('drive_kp', 'drive_ki'):
            v = getattr(self, k)
            if v is not None and not (isinstance(v, (int, float)) and math.isfinite(v)):
                raise ConfigError(f'sim.{k}: must be finite or None, got {v!r}')


@dataclass
class Measurement:
    """One sample as the plant/drive reports it (docs/architecture.md section 3, plant/state)."""

    t: float
    th_m: float      # measured motor angle / n [rad]
    th_e: float      # measured pedal angle [rad]
    w_m: float       # motor velocity / n [rad/s] (true)
    w_e: float       # pedal velocity [rad/s] (true)
    tau_m: float     # applied actuator torque over the last period [Nm, output side]
    tau_s: float     # K (th_e - th_m) from the measured angles [Nm]
    k: int = 0


class CoupledModel:
    """Continuous linear model of motor + spring + environment, and its discretisation.

    ``case``: 'A' end effector with inertia (x = th_m, w_m, th_e, w_e); 'B' massless
    with damping (x = th_m, w_m, th_e); 'C' massless, no damping (x = th_m, w_m, th_e
    algebraic); 'M' motion source (x = th_m, w_m; input th_e).
    Inputs ``u = [tau, d]``: tau = actuator + friction torque; d = tau_ext + Ke rest
    (linear environments) or th_e (motion source).
    """

    def __init__(self, J, B, K, env: Environment, Je: float = 0.0):
        self.J, self.B, self.K = float(J), float(B), float(K)
        if not (self.J > 0 and self.K > 0 and self.B >= 0):
            raise ConfigError(f'plant needs J > 0, K > 0, B >= 0 (got J={J}, K={K}, B={B})')
        self.env = env
        # the motor row of every case is the one plant model (thesis Fig. 2.2)
        Am, Bm = motor_matrices(self.J, self.B, self.K)
        if isinstance(env, MotionSource):
            self.case = 'M'
            self.Me = self.Be = self.Ke = 0.0
            A, Bu = Am, Bm
        elif isinstance(env, LinearEnvironment):
            Me = env.mass + Je
            Be, Ke = env.damping, env.stiffness
            self.Me, self.Be, self.Ke = Me, Be, Ke
            if Me > 0:
                self.case = 'A'
                A = np.zeros((4, 4))
                A[:2, :2], A[1, 2] = Am, Bm[1, 1]
                A[2, 3] = 1.0
                A[3, :] = (K / Me, 0.0, -(K + Ke) / Me, -Be / Me)
                Bu = np.array([[0.0, 0.0], [Bm[1, 0], 0.0], [0.0, 0.0], [0.0, 1.0 / Me]])
            elif Be > 0:
                self.case = 'B'
                A = np.zeros((3, 3))
                A[:2, :2], A[1, 2] = Am, Bm[1, 1]
                A[2, :] = (K / Be, 0.0, -(K + Ke) / Be)
                Bu = np.array([[0.0, 0.0], [Bm[1, 0], 0.0], [0.0, 1.0 / Be]])
            else:
                self.case = 'C'
                # massless, undamped end effector: th_e = (K th_m + d)/(K + Ke), so the
                # motor sees the series stiffness K Ke/(K + Ke)
                ks = K * Ke / (K + Ke)
                A, _ = motor_matrices(self.J, self.B, ks)
                Bu = np.array([[0.0, 0.0], [Bm[1, 0], K / ((K + Ke) * J)]])
        else:
            raise ConfigError(f'unknown environment {env!r}')
        self.A, self.Bu = A, Bu
        self.n = A.shape[0]

    def discretise(self, h: float):
        """(Phi, G_tau, G_d0, G_d1): x+ = Phi x + G_tau tau + G_d0 d_k + G_d1 d_k+1.

        tau is held; d is held for linear environments (G_d1 = 0) and linear over h
        for the motion source (FOH)."""
        if self.case == 'M':
            Phi, G0, G1 = foh(self.A, self.Bu, h)
            return Phi, G0[:, 0] + G1[:, 0], G0[:, 1].copy(), G1[:, 1].copy()
        Phi, G = zoh(self.A, self.Bu, h)
        return Phi, G[:, 0].copy(), G[:, 1].copy(), np.zeros(self.n)

    def outputs(self, x, d):
        """(th_m, w_m, th_e, w_e, tau_s) from the state (d: current input; motion: th_e)."""
        K = self.K
        th_m, w_m = x[0], x[1]
        if self.case == 'A':
            th_e, w_e = x[2], x[3]
        elif self.case == 'B':
            th_e = x[2]
            w_e = (K * (th_m - th_e) - self.Ke * th_e + d) / self.Be
        elif self.case == 'C':
            th_e = (K * th_m + d) / (K + self.Ke)
            w_e = K * w_m / (K + self.Ke)
        else:
            th_e, w_e = d, math.nan   # w_e supplied by the trajectory
        return th_m, w_m, th_e, w_e, K * (th_e - th_m)


def coupled_model(cfg: SystemConfig, options: PlantOptions, env: Environment) -> CoupledModel:
    out = cfg.output_side().plant
    return CoupledModel(out.inertia, out.damping, out.stiffness, env,
                        options.end_effector_inertia)


class PlantSimulator:
    """Single-point SEA + environment simulator, one ``step(command)`` per control period."""

    def __init__(self, cfg: SystemConfig, options: PlantOptions | None = None,
                 environment: Environment | None = None, seed: int | None = 0,
                 initial_state=None):
        options = PlantOptions() if options is None else options
        environment = LinearEnvironment() if environment is None else environment
        if not isinstance(cfg, SystemConfig):
            raise ConfigError('cfg must be a SystemConfig')
        self.cfg = cfg
        self.options = options
        self.environment = environment
        self.model = coupled_model(cfg, options, environment)
        self.out_cfg = cfg.output_side()
        self.Ts = cfg.loop.period
        self.mode = cfg.command_mode
        n = cfg.plant.transmission_ratio
        if self.mode == 'velocity':
            ratio = options.drive_rate_hz / cfg.loop.rate_hz
            m = int(round(ratio))
            if m < 1 or abs(ratio - m) > 1e-9 * ratio:
                raise ConfigError(f'sim.drive_rate_hz ({options.drive_rate_hz}) must be an '
                                  f'integer multiple of loop.rate_hz ({cfg.loop.rate_hz})')
            self.nsub = m
            mc = self.out_cfg.motion_controller
            kp = mc.kp if options.drive_kp is None else output_side_value(
                'motion_controller.kp', options.drive_kp, n)
            ki = mc.ki if options.drive_ki is None else output_side_value(
                'motion_controller.ki', options.drive_ki, n)
            typ = 'pi' if ki != 0.0 else 'p'
            self._drive_tf = motion_controller(MotionControllerParams(type=typ, kp=kp, ki=ki),
                                               self.Ts / m)
            self._drive_vel_tf = velocity_estimate(options.drive_velocity_cutoff, self.Ts / m)
            # the drive's own loop against the clamped pedal must be stable at its rate
            drive_cfg = SystemConfig.from_flat({
                'plant.stiffness': self.out_cfg.plant.stiffness,
                'plant.inertia': self.out_cfg.plant.inertia,
                'plant.damping': self.out_cfg.plant.damping,
                'plant.transmission_ratio': 1.0, 'torque_controller.type': 'p',
                'torque_controller.kp': 0.0, 'motion_controller.type': typ,
                'motion_controller.kp': kp, 'motion_controller.ki': ki,
                'velocity_filter.cutoff': options.drive_velocity_cutoff,
                'environment.type': 'null', 'loop.rate_hz': options.drive_rate_hz})
            check_sampled_stability(drive_cfg)
        else:
            self.nsub = options.substeps
        self.h = self.Ts / self.nsub
        self.Phi, self.G_tau, self.G_d0, self.G_d1 = self.model.discretise(self.h)
        self.PhiT, self.G_tauT, self.G_d0T, _ = self.model.discretise(self.Ts)
        if self.mode != 'velocity' and self.model.case == 'M':
            self._period_map = self._substep_composition()
        self.q_m = (2 * math.pi / (options.motor_counts_per_rev * n)
                    if options.motor_counts_per_rev else 0.0)
        self.q_e = (2 * math.pi / options.end_effector_counts_per_rev
                    if options.end_effector_counts_per_rev else 0.0)
        self.seed = seed
        self._stuck = False
        self.reset(initial_state)

    # -- state ----------------------------------------------------------------------
    def reset(self, initial_state=None) -> None:
        self.rng = np.random.default_rng(self.seed)
        self.x = np.zeros(self.model.n)
        if initial_state is not None:
            x0 = np.asarray(initial_state, dtype=float).reshape(-1)
            if x0.shape != self.x.shape or not np.all(np.isfinite(x0)):
                raise ValueError(f'initial_state must be {self.x.shape} finite values')
            self.x[:] = x0
        self.k = 0
        self.t = 0.0
        self.tau_applied = 0.0
        self.safe = False
        self.rejected = 0
        self._impacts: list[tuple[float, float, float]] = []
        if self.mode == 'velocity':
            self._drive = DiscreteFilter(self._drive_tf)
            self._drive_vel = DiscreteFilter(self._drive_vel_tf)
            th0 = self._quantise(self.x[0], self.q_m)
            self._drive_vel.reset(th0, 0.0)
        self._measure()

    def _env_input(self, t: float) -> float:
        env = self.environment
        if self.model.case == 'M':
            return float(env.trajectory.position(t))
        return self.model.Ke * env.rest

    @staticmethod
    def _quantise(v: float, q: float) -> float:
        return q * math.floor(v / q + 0.5) if q else v

    def _measure(self) -> None:
        d = self._env_input(self.t) + self._impact_torque(self.t, self.t)
        th_m, w_m, th_e, w_e, _ = self.model.outputs(self.x, d)
        if self.model.case == 'M':
            w_e = float(self.environment.trajectory.velocity(self.t))
        o = self.options
        nm = o.motor_noise_std * self.rng.standard_normal() if o.motor_noise_std else 0.0
        ne = o.end_effector_noise_std * self.rng.standard_normal() \
            if o.end_effector_noise_std else 0.0
        th_m_q = self._quantise(th_m + nm, self.q_m)
        th_e_q = self._quantise(th_e + ne, self.q_e)
        K = self.model.K
        self._meas = Measurement(self.t, th_m_q, th_e_q, w_m, w_e, self.tau_applied,
                                 K * (th_e_q - th_m_q), self.k)
        self._true = (th_m, w_m, th_e, w_e, K * (th_e - th_m))

    def measure(self) -> Measurement:
        """The sample at the current time (fixed until the next step)."""
        return self._meas

    def true_outputs(self) -> tuple:
        """(th_m, w_m, th_e, w_e, tau_s) without encoder effects or noise."""
        return self._true

    @property
    def state(self) -> np.ndarray:
        return self.x.copy()

    # -- disturbances / safety ----------------------------------------------------------
    def impact(self, torque: float, duration: float, start: float | None = None) -> None:
        """External torque ``torque`` [Nm] on the pedal for ``duration`` s from now (or
        ``start``); its impulse torque*duration is applied exactly. No effect on a
        motion source (it imposes the position)."""
        if not (math.isfinite(torque) and math.isfinite(duration) and duration > 0):
            raise ValueError('impact needs a finite torque and a duration > 0')
        t0 = self.t if start is None else float(start)
        self._impacts.append((t0, t0 + duration, float(torque)))

    def _impact_torque(self, a: float, b: float) -> float:
        """Mean impact torque over [a, b) (the value at a if a == b)."""
        if not self._impacts:
            return 0.0
        total = 0.0
        for t0, t1, tq in self._impacts:
            if b > a:
                ov = min(b, t1) - max(a, t0)
                if ov > 0:
                    total += tq * ov / (b - a)
            elif t0 <= a < t1:
                total += tq
        return total

    def safe_state(self) -> None:
        """Latch the safe state: zero torque (torque mode) / zero velocity (velocity mode)
        until ``enable()``."""
        self.safe = True

    def enable(self) -> None:
        self.safe = False

    # -- stepping -------------------------------------------------------------------
    def step(self, command: float) -> Measurement:
        """Advance one control period with ``command`` (tau_m or w_ref) held."""
        if not math.isfinite(command):
            self.rejected += 1
            command = 0.0
        if self.safe:
            command = 0.0
        if self._impacts:
            self._impacts = [im for im in self._impacts if im[1] > self.t - 1e-15]
        if self.mode == 'velocity':
            self._step_velocity(command)
        else:
            self._step_torque(command)
        self.k += 1
        self.t = self.k * self.Ts
        self._measure()
        return self._meas

    def _step_torque(self, command: float) -> None:
        tl = self.options.torque_limit
        tau = tl if command > tl else (-tl if command < -tl else command)
        self.tau_applied = tau
        m = self.model
        if m.case != 'M' and self.options.coulomb_friction == 0.0 and not self._impacts:
            d = self._env_input(self.t)
            self.x = self.PhiT @ self.x + self.G_tauT * tau + self.G_d0T * d
            return
        if m.case == 'M' and self.options.coulomb_friction == 0.0:
            A, B, W = self._period_map
            self.x = A @ self.x + B * tau + W @ self._motion_at_substeps()
            return
        self._substeps(lambda x, j: tau)

    def _motion_at_substeps(self) -> np.ndarray:
        """The motion source at the nsub + 1 sub-step boundaries of the current period,
        in one call (``position_grid``: a trajectory's cheapest way to give them)."""
        return self.environment.trajectory.position_grid(self.k * self.Ts, self.h,
                                                         self.nsub + 1)

    def _substep_composition(self):
        """(A, B, W): the ``nsub`` FOH sub-steps of one period with tau held, composed:
        x+ = A x + B tau + W @ d_at, with d_at the motion source at the nsub + 1
        sub-step boundaries. The same map as the sub-step loop, in three products
        instead of 4 * nsub (the simulator's 1 kHz real-time step spent ~30 % of its
        CPU in that loop)."""
        N, n = self.nsub, self.model.n
        P = [np.eye(n)]
        for _ in range(N):
            P.append(self.Phi @ P[-1])                   # P[k] = Phi^k
        B = sum(P[N - 1 - j] @ self.G_tau for j in range(N))
        W = np.zeros((n, N + 1))
        for j in range(N):   # sub-step j uses d_j (weight G_d0) and d_j+1 (weight G_d1)
            W[:, j] += P[N - 1 - j] @ self.G_d0
            W[:, j + 1] += P[N - 1 - j] @ self.G_d1
        return P[N], B, W

    def _substeps(self, torque_of) -> None:
        m = self.model
        h = self.h
        Fc = self.options.coulomb_friction
        t0 = self.k * self.Ts
        if m.case == 'M':
            d_at = self._motion_at_substeps()
            d0 = float(d_at[0])
        else:
            d0 = self._env_input(t0)
        x = self.x
        total = 0.0
        for j in range(self.nsub):
            ta = t0 + j * h
            tb = t0 + (j + 1) * h
            tau = torque_of(x, j)
            total += tau
            if m.case == 'M':
                d1 = float(d_at[j + 1])
            else:
                d0 = d1 = self._env_input(ta) + self._impact_torque(ta, tb)
            tau_net = tau
            if Fc > 0.0:
                tau_net += self._friction(x, tau, d0)
            x = self.Phi @ x + self.G_tau * tau_net + self.G_d0 * d0 + self.G_d1 * d1
            if Fc > 0.0 and self._stuck:
                x[1] = 0.0
            d0 = d1
        self.x = x
        self.tau_applied = total / self.nsub

    def _friction(self, x, tau, d) -> float:
        """Coulomb friction torque held over the next sub-step (stiction at rest)."""
        Fc = self.options.coulomb_friction
        self._stuck = False
        w = x[1]
        if abs(w) > self.options.stiction_velocity:
            return -Fc if w > 0 else Fc
        _, _, _, _, tau_s = self.model.outputs(x, d)
        net = tau + tau_s - self.model.B * w
        if abs(net) <= Fc:
            self._stuck = True
            return -net
        return -Fc if net > 0 else Fc

    def _step_velocity(self, w_ref: float) -> None:
        drive, vel = self._drive, self._drive_vel
        tl = self.options.torque_limit
        q = self.q_m

        def torque_of(x, j):
            w_hat = vel.step(self._quantise(x[0], q))
            e = w_ref - w_hat
            tau = drive.output(e)
            if tau > tl or tau < -tl:
                t_f = drive.output_frozen(e)
                if (tau > tl and t_f < tau) or (tau < -tl and t_f > tau):
                    tau = t_f
                drive.commit(e, tau)
                return tl if tau > tl else (-tl if tau < -tl else tau)
            drive.commit(e, tau)
            return tau

        self._substeps(torque_of)
