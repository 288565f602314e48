"""Load controllers for the RSA: one batched interface from measurements to commands, shared by
the baseline laws and (later) trained policies (issue 9; the laws' derivations in their
docstrings, the estimator's in :class:`BodyVelocityEstimator`).

A controller states what it reads, ``sensors`` (what the car can measure: body and wheel
accelerometers, the absorber's deflection and its rate, stroke, generator speed and current,
vehicle speed) or ``full_state`` (adds the true body and wheel velocities), and what it
commands, a load resistance (ohm) or a damping at the wheel (N s/m). A damping is turned into
the load the RSA can present at the present stroke by the physics-level map
(:class:`~regen_suspension.designs.load_map.LoadMap`), clipped to the band that load realizes
there, so every law acts only through a realizable load.

Sign conventions (the simulator's): z up; deflection ``s = z_s - z_u``, its rate
``v_rel = v_s - v_u``; a damping c puts ``-c v_rel`` on the body and ``+c v_rel`` on the wheel.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar, Literal

import numpy as np
from pydantic import Field, model_validator

from ..common.config import FrozenModel
from ..numerics import portable_math as pm
from ..numerics.portable_linalg import care_gain


@dataclass(frozen=True)
class Measurements:
    """One control instant of a batch of cars (arrays [N], SI). Sensor fields are always set;
    the full-state fields are None for a controller that reads ``sensors``."""

    dt_s: float
    body_accel_m_s2: np.ndarray
    wheel_accel_m_s2: np.ndarray
    deflection_m: np.ndarray
    deflection_rate_m_s: np.ndarray
    stroke_m: np.ndarray
    rotor_speed_rad_s: np.ndarray
    current_a: np.ndarray
    speed_m_s: np.ndarray
    body_velocity_m_s: np.ndarray | None = None
    wheel_velocity_m_s: np.ndarray | None = None
    tyre_deflection_m: np.ndarray | None = None  # z_u - z_r, 0 at static equilibrium


class Controller(FrozenModel):
    """A batched control law; subclasses set ``reads`` and ``commands`` and implement
    :meth:`command`. Its gains are validated fields (unknown keys are errors); any memory
    (an estimator's state) lives in the :class:`ControllerState` it creates."""

    reads: ClassVar[Literal["sensors", "full_state"]] = "full_state"
    commands: ClassVar[Literal["load", "damping"]] = "damping"

    def start(self, n_cars: int) -> ControllerState:
        """Fresh per-car memory for a batch of ``n_cars``."""
        return ControllerState(n_cars)

    def command(self, m: Measurements, state: ControllerState) -> np.ndarray:
        """The per-car command: load (ohm) or damping at the wheel (N s/m)."""
        raise NotImplementedError


class ControllerState:
    """Per-car memory of a controller: the body-velocity estimator of the sensor laws."""

    def __init__(self, n_cars: int) -> None:
        self.body_velocity_m_s = np.zeros(n_cars)
        self.gain: np.ndarray | None = None  # a state-feedback law's gain


class FixedLoad(Controller):
    """A constant load resistance (ohm; inf: open circuit)."""

    commands: ClassVar = "load"
    reads: ClassVar = "sensors"
    load_resistance_ohm: float = Field(
        ge=0, allow_inf_nan=True, description="R_L (ohm), 0 short, inf open (NaN refused)"
    )

    def command(self, m: Measurements, state: ControllerState) -> np.ndarray:
        return np.full(m.stroke_m.shape, self.load_resistance_ohm)


class FixedDamping(Controller):
    """A constant damping at the wheel (N s/m) through the load map: the load follows the
    stroke so that the damping stays the commanded one where it is realizable."""

    reads: ClassVar = "sensors"
    damping_n_s_per_m: float = Field(ge=0, description="wheel damping (N s/m)")

    def command(self, m: Measurements, state: ControllerState) -> np.ndarray:
        return np.full(m.stroke_m.shape, self.damping_n_s_per_m)


class _Banded(Controller):
    """A semi-active law with a damping floor and ceiling (N s/m at the wheel)."""

    min_damping_n_s_per_m: float = Field(200.0, ge=0, description="floor (N s/m)")
    max_damping_n_s_per_m: float = Field(3000.0, gt=0, description="ceiling (N s/m)")

    @model_validator(mode="after")
    def _check_band(self):
        if self.max_damping_n_s_per_m <= self.min_damping_n_s_per_m:
            raise ValueError(
                f"max_damping_n_s_per_m={self.max_damping_n_s_per_m} must exceed "
                f"min_damping_n_s_per_m={self.min_damping_n_s_per_m}"
            )
        return self

    def _realize(self, force_on_body: np.ndarray, v_rel: np.ndarray) -> np.ndarray:
        """The damping that puts a desired force on the body (N), ``-c v_rel``, clipped to
        the band; where it would need the opposite sign (an active force), the floor."""
        with np.errstate(divide="ignore", invalid="ignore"):
            c = np.where(v_rel != 0.0, -force_on_body / v_rel, 0.0)
        c = np.where(c > 0.0, c, 0.0)
        return np.clip(c, self.min_damping_n_s_per_m, self.max_damping_n_s_per_m)


class Skyhook(_Banded):
    """Continuous clipped skyhook (Karnopp 1974): the body force ``-c_sky v_s``, realized by
    ``c = c_sky v_s / v_rel`` where that is dissipative, the floor elsewhere."""

    sky_damping_n_s_per_m: float = Field(2500.0, ge=0, description="c_sky (N s/m)")

    def command(self, m: Measurements, state: ControllerState) -> np.ndarray:
        v_s = _body_velocity(self, m)
        return self._realize(-self.sky_damping_n_s_per_m * v_s, m.deflection_rate_m_s)


class SkyhookOnOff(_Banded):
    """On-off skyhook: the ceiling where ``v_s v_rel > 0``, the floor elsewhere."""

    def command(self, m: Measurements, state: ControllerState) -> np.ndarray:
        on = _body_velocity(self, m) * m.deflection_rate_m_s > 0.0
        return np.where(on, self.max_damping_n_s_per_m, self.min_damping_n_s_per_m)


class Groundhook(_Banded):
    """Groundhook (Valášek 1997): the wheel force ``-c_gnd v_u``; the damper puts
    ``+c v_rel`` on the wheel, so ``c = -c_gnd v_u / v_rel`` where dissipative."""

    ground_damping_n_s_per_m: float = Field(2500.0, ge=0, description="c_gnd (N s/m)")

    def command(self, m: Measurements, state: ControllerState) -> np.ndarray:
        v_u = _wheel_velocity(self, m)
        # a wheel force -c_g v_u is a body force +c_g v_u through the damper
        return self._realize(self.ground_damping_n_s_per_m * v_u, m.deflection_rate_m_s)


class Hybrid(_Banded):
    """Hybrid skyhook-groundhook: ``c = α c_sh + (1 - α) c_gh`` of the two unclipped laws,
    clipped to the band."""

    sky_damping_n_s_per_m: float = Field(2500.0, ge=0)
    ground_damping_n_s_per_m: float = Field(2500.0, ge=0)
    sky_share: float = Field(0.7, ge=0, le=1, description="α")

    def command(self, m: Measurements, state: ControllerState) -> np.ndarray:
        v_rel = m.deflection_rate_m_s
        v_s, v_u = _body_velocity(self, m), _wheel_velocity(self, m)
        force = (
            -self.sky_share * self.sky_damping_n_s_per_m * v_s
            + (1 - self.sky_share) * self.ground_damping_n_s_per_m * v_u
        )
        return self._realize(force, v_rel)


class MixedSkyhookAdd(_Banded):
    """Mixed skyhook / acceleration-driven damping (Savaresi & Spelta 2007): on-off skyhook
    where ``a_s² <= α² v_s²`` (the body's motion is slow against the crossover α), on-off
    ADD (the ceiling where ``a_s v_rel > 0``) elsewhere."""

    crossover_rad_s: float = Field(2 * np.pi * 2.0, gt=0, description="α (rad/s)")

    def command(self, m: Measurements, state: ControllerState) -> np.ndarray:
        v_s, a_s, v_rel = _body_velocity(self, m), m.body_accel_m_s2, m.deflection_rate_m_s
        skyhook = v_s * v_rel > 0.0
        add = a_s * v_rel > 0.0
        crossover = self.crossover_rad_s * v_s
        on = np.where(a_s * a_s <= crossover * crossover, skyhook, add)
        return np.where(on, self.max_damping_n_s_per_m, self.min_damping_n_s_per_m)


class ClippedLqr(_Banded):
    """Clipped optimal control (Tseng & Hedrick 1994): the LQR force of the linear quarter
    car with an ideal actuator, realized by the damping where it dissipates (the floor
    elsewhere). Design model: body and wheel masses, spring and tyre of ``vehicle`` (the
    absorber's inertance and a mount left out), states ``(s, v_s, z_u - z_r, v_u)``, the road
    velocity as the disturbance; cost ``∫ a_s² + q_s s² + q_t (z_u - z_r)² + r F² dt`` with
    ``a_s = (-k s + F)/m_s`` (a cross term), solved by the continuous Riccati equation."""

    vehicle: str = Field("passenger_v1", description="the design model's corner (a name)")
    travel_weight_1_per_s4: float = Field(100.0, ge=0, description="q_s (1/s^4)")
    tyre_weight_1_per_s4: float = Field(1e4, ge=0, description="q_t (1/s^4)")
    force_weight_1_per_kg2: float = Field(1e-7, gt=0, description="r (1/kg^2)")

    @model_validator(mode="after")
    def _check_vehicle(self):
        from ..designs.presets import VEHICLES

        if self.vehicle not in VEHICLES:
            raise ValueError(f"vehicle {self.vehicle!r} is unknown; valid: {', '.join(VEHICLES)}")
        return self

    def gain(self) -> np.ndarray:
        """The state feedback K (F = -K x) of the design model, solved in plain floats
        (:mod:`regen_suspension.numerics.portable_linalg`: LAPACK's bits depend on the CPU),
        from the stabilizing gain of a passive damper of 1 kN s/m."""
        from ..designs.presets import VEHICLES

        car = VEHICLES[self.vehicle]
        m_s, m_u = car.sprung_mass_kg, car.unsprung_mass_kg
        k, k_t = car.spring_stiffness_n_per_m, car.tire_stiffness_n_per_m
        # x = (s, v_s, z_u - z_r, v_u); F on the body (+), on the wheel (-)
        a = [[0.0, 1.0, 0.0, -1.0], [-k / m_s, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0],
             [k / m_u, 0.0, -k_t / m_u, 0.0]]  # fmt: skip
        b = [[0.0], [1 / m_s], [0.0], [-1 / m_u]]
        # a_s = c_x x + d F: cost a_s² + x' Q0 x + r F², its cross term a_s² = ... + 2 x' c_x' d F
        c_x, d = [-k / m_s, 0.0, 0.0, 0.0], 1 / m_s
        q = [[c_x[i] * c_x[j] for j in range(4)] for i in range(4)]
        q[0][0] += self.travel_weight_1_per_s4
        q[2][2] += self.tyre_weight_1_per_s4
        r = [[d * d + self.force_weight_1_per_kg2]]
        cross = [[c * d] for c in c_x]
        passive = [[0.0, 1000.0, 0.0, -1000.0]]  # F = -c (v_s - v_u)
        gain, _ = care_gain(a, b, q, r, cross, passive)
        return np.array(gain[0])

    def start(self, n_cars: int) -> ControllerState:
        state = ControllerState(n_cars)
        state.gain = self.gain()
        return state

    def command(self, m: Measurements, state: ControllerState) -> np.ndarray:
        v_s, v_u = _body_velocity(self, m), _wheel_velocity(self, m)
        tyre = _full_state(self, m.tyre_deflection_m, "tyre's deflection")
        g = state.gain  # the sum in a fixed order (a BLAS product's depends on the CPU)
        force = -(g[0] * m.deflection_m + g[1] * v_s + g[2] * tyre + g[3] * v_u)
        return self._realize(force, m.deflection_rate_m_s)


class BodyVelocityEstimator(FrozenModel):
    """The sensor laws' body velocity: the accelerometer integrated by a leaky integrator,
    ``v' = a - ω_c v`` (a first-order high-pass on the velocity at ``ω_c``), which forgets
    the accelerometer's offset and the integration drift; below ``ω_c`` the estimate is
    attenuated (the body mode, 1.2 Hz, sits well above the default 0.2 Hz)."""

    cutoff_hz: float = Field(0.2, gt=0, le=5, description="f_c (Hz)")

    def update(self, state: ControllerState, body_accel: np.ndarray, dt: float) -> np.ndarray:
        """Advance the estimate over dt (s) by the exact update of the linear filter for an
        acceleration held over the interval."""
        w = 2 * np.pi * self.cutoff_hz
        decay = pm.exp(-w * dt)
        state.body_velocity_m_s = decay * state.body_velocity_m_s + (1 - decay) / w * body_accel
        return state.body_velocity_m_s


def _full_state(controller: Controller, value: np.ndarray | None, what: str) -> np.ndarray:
    """A full-state field of the measurements, or an error naming the law and the field."""
    if value is None:
        raise ValueError(
            f"{type(controller).__name__} reads the {what}: give it full_state, or wrap it in "
            "SensorLaw for the estimator"
        )
    return value


def _body_velocity(controller: Controller, m: Measurements) -> np.ndarray:
    return _full_state(controller, m.body_velocity_m_s, "body velocity")


def _wheel_velocity(controller: Controller, m: Measurements) -> np.ndarray:
    return _full_state(controller, m.wheel_velocity_m_s, "wheel velocity")


class SensorLaw(Controller):
    """A full-state law on sensors only: the body velocity from the accelerometer
    (:class:`BodyVelocityEstimator`), the wheel's as that less the measured deflection rate,
    and (for the LQR) the tyre's deflection from the corner's force balance: the tyre carries
    the dynamic load of both masses, ``-k_t (z_u - z_r) = m_s a_s + m_u a_u`` (the design
    vehicle's masses; its tyre damping and the mount's node, which moves with the body, left
    out)."""

    reads: ClassVar = "sensors"
    law: Skyhook | SkyhookOnOff | Groundhook | Hybrid | MixedSkyhookAdd | ClippedLqr
    estimator: BodyVelocityEstimator = Field(default_factory=BodyVelocityEstimator)

    def start(self, n_cars: int) -> ControllerState:
        return self.law.start(n_cars)

    def command(self, m: Measurements, state: ControllerState) -> np.ndarray:
        v_s = self.estimator.update(state, m.body_accel_m_s2, m.dt_s)
        estimated = {"body_velocity_m_s": v_s, "wheel_velocity_m_s": v_s - m.deflection_rate_m_s}
        if isinstance(self.law, ClippedLqr):
            estimated["tyre_deflection_m"] = tyre_deflection_from_accelerations(
                self.law.vehicle, m.body_accel_m_s2, m.wheel_accel_m_s2
            )
        return self.law.command(Measurements(**{**m.__dict__, **estimated}), state)


def tyre_deflection_from_accelerations(
    vehicle: str, body_accel_m_s2: np.ndarray, wheel_accel_m_s2: np.ndarray
) -> np.ndarray:
    """``z_u - z_r`` (m, 0 at static equilibrium) of the named corner from its two
    accelerometers (:class:`SensorLaw`)."""
    from ..designs.presets import VEHICLES

    car = VEHICLES[vehicle]
    dynamic_load = car.sprung_mass_kg * body_accel_m_s2 + car.unsprung_mass_kg * wheel_accel_m_s2
    return -dynamic_load / car.tire_stiffness_n_per_m


#: The laws by the names the CLI will take (issue 9); the passive dampers are plants, not laws.
CONTROLLERS: dict[str, type[Controller]] = {
    "fixed-load": FixedLoad,
    "fixed-damping": FixedDamping,
    "skyhook": Skyhook,
    "skyhook-on-off": SkyhookOnOff,
    "groundhook": Groundhook,
    "hybrid": Hybrid,
    "mixed-sh-add": MixedSkyhookAdd,
    "lqr": ClippedLqr,
}
