"""The regenerative shock absorber as a port: stroke state + load command -> force and ledger.

Sign convention: ``force_n`` is the force the absorber exerts on its upper plate along +x
(x positive when the plates move apart). It opposes the motion, so it is positive while the
absorber is compressed (x' < 0), as the paper plots it (its +44.55 N peak). The power the
absorber takes from whatever drives it is ``input_power_w = -force_n * x'``.

Two force models (``docs/physics.md`` §4):

* :class:`PhysicalForceModel` (default), from virtual work on the one-degree-of-freedom
  linkage with kinetic energy ``T = J_tot (g x')^2 / 2``:

      force = -g (J_tot α + r T_G + T_mesh) - friction(x'),   α = g x'' + g' x'^2

  so ``input power = dT/dt + harvested + copper + threshold + magnetic + friction`` holds
  identically. ``force = -B(x) x'' + (rest)`` with reflected inertance ``B = J_tot g^2``.
* :class:`PaperForceModel`: the published model as it must have been computed to give the
  published figures. Not energy-consistent; kept to reproduce the paper, labelled as such.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated, Literal

import numba
import numpy as np
from numpy.typing import ArrayLike
from pydantic import Field, model_validator

from ..common.columns import COLUMNS
from ..common.config import FrozenModel
from ..numerics import portable_math as pm
from ..numerics.arrays import FloatArray, as_float_array
from ..numerics.formula import formula
from .gears import EpicyclicGear
from .generator import (
    GeneratorOutput,
    ResistiveGenerator,
    TestBenchGenerator,
    inductive_current_split,
    machine_power_split,
    quasi_static_current,
)
from .mechanism import ArmMechanism, arm_transmission
from .prototype import (
    PROTOTYPE_PLATE_INERTIA_KG_M2,
    PROTOTYPE_ROTOR_INERTIA_KG_M2,
    prototype_gear,
    prototype_mechanism,
)


@formula
def smoothed_sign(v, vs):
    """The sign of a velocity v smoothed over vs (m/s): ``tanh(v / vs)``, which keeps the
    Coulomb forces Lipschitz for a fixed-step integrator."""
    return pm.tanh(v / vs)


@formula
def absorber_force_terms(g, g_slope, lever, inertia_gain, v, ratio, torque, mesh_loss, fc, cv,
                         smooth):  # fmt: skip
    """Force terms on the upper plate (N) and the friction loss (W); a pure formula on floats
    or arrays, shared with the simulator kernel.

    ``lever`` is g for the physical model (the paper model substitutes its static ratio),
    ``inertia_gain`` J_tot (kg m^2), ``torque`` the generator torque (N m, signed with ω),
    ``mesh_loss = 1/η - 1``, ``smooth`` the smoothed sign of the stroke rate
    (:func:`smoothed_sign`). Returns (inertance kg, velocity-squared force, generator force,
    friction force, friction loss); the inertial force is ``-inertance x''``.
    """
    inertance = lever * inertia_gain * g
    velocity_squared = -lever * inertia_gain * g_slope * v * v
    generator_force = -lever * ratio * torque
    mesh_torque = mesh_loss * ratio * torque
    linkage = -(fc * smooth + cv * v)
    friction_force = -lever * mesh_torque + linkage
    friction_loss = mesh_torque * g * v - linkage * v
    return inertance, velocity_squared, generator_force, friction_force, friction_loss


@formula
def transmitted_mesh_terms(g, g_slope, v, j_down, ratio, torque, mesh_loss, smooth):
    """The mesh friction of the ``"transmitted_torque"`` loss model as a function of the
    stroke acceleration x'': the friction torque at the first carrier is ``μ s σ T_t`` with
    ``T_t = tt_accel x'' + tt_rest`` the torque the teeth carry (generator torque plus the
    inertial torque of the inertia ``j_down`` beyond the first carrier), ``σ = sign(T_t)``,
    ``μ = mesh_loss`` and ``s = sign(g) smooth`` the smoothed sign of the rotation.
    On branch σ the plate sees the extra inertance ``σ d_inertance`` (kg) and force
    ``σ d_force`` (N), and the friction dissipates ``σ power_per_torque T_t`` (W, >= 0).
    Returns (d_inertance, d_force, tt_accel N m s²/m, tt_rest N m, power_per_torque rad/s)."""
    s = np.sign(g) * smooth
    tt_accel = j_down * g
    tt_rest = j_down * g_slope * v * v + ratio * torque
    d_inertance = mesh_loss * s * g * tt_accel
    d_force = -g * mesh_loss * s * tt_rest
    return d_inertance, d_force, tt_accel, tt_rest, mesh_loss * s * g * v


@formula
def gear_drag_terms(g, v, coulomb, viscous, smooth):
    """The gears' no-load drag at the first carrier, ``T_D = T_C s + C_v ω_c`` (``ω_c =
    g x'``, ``s = sign(g) smooth`` the smoothed sign of the rotation): (force on the plate N,
    loss W >= 0)."""
    torque = coulomb * np.sign(g) * smooth + viscous * g * v
    return -g * torque, torque * g * v


# -- the compiled port: kernel parameters (layout ``A_*``) and the per-sample formula ----------
RSA_KIND = 2  # kernel kind code (the passive dampers' are in .damper)
# (a new parameter: its name before the count, its value in kernel_parameters, its use)
(A_REST, A_TOGGLE, A_FOLD, A_HALFP, A_XMIN, A_XMAX, A_RATIO, A_JTOT, A_MESH, A_FC, A_CV, A_VS,
 A_K, A_RA, A_IND, A_VD, A_IRATED, A_PRATED, A_VMIN, A_STANDBY, A_RCONV, A_VSWITCH, A_CHARGE,
 A_TRANSMITTED, A_JDOWN, A_DRAGC, A_DRAGV, A_BUSEMF, A_XPERW,
 N_RSA_PARAMETERS, *_) = COLUMNS  # fmt: skip


@numba.njit(inline="always", cache=True, error_model="numpy")
def rsa_port(ap, load, x, xd, current, smooth):
    """The RSA at stroke x (m, inside the mechanism), stroke rate xd (m/s), load (ohm) and
    armature current state (A, used only with inductance) and the smoothed sign of the
    stroke rate ``smooth`` (:func:`smoothed_sign` with ``ap[A_VS]``), from the kernel
    parameters ``ap`` of :meth:`RegenerativeAbsorber.kernel_parameters`. Scalars; compiled
    into the kernel (which evaluates the tanh in a pass of its own: a libm call inside a loop
    keeps the rest of it from overlapping across cars).

    Returns (inertance kg, force without the inertial term N, electrical power out of the
    armature W (``e i - i^2 R_a - V_d |i|``: the load's (converter's) power plus, with
    inductance, the magnetic power; the converter's split is the right-hand side's), copper
    W, threshold W, friction W, current A, current forcing N A/s and decay λ 1/s (``di/dt =
    N - λ i``; zero without inductance), rotor speed rad/s, the port's largest incremental
    damping at the plate N s/m, which sets the step size, and the mesh friction's
    acceleration-dependent terms of :func:`transmitted_mesh_terms` (zeros for the
    generator-torque loss model))."""
    _, g, g_slope = arm_transmission(x, ap[A_REST], ap[A_TOGGLE], ap[A_FOLD], ap[A_HALFP])
    ratio = ap[A_RATIO]
    rotor_speed = ratio * g * xd
    k, r_a, inductance, v_d = ap[A_K], ap[A_RA], ap[A_IND], ap[A_VD]
    onset = v_d + ap[A_VMIN]  # the EMF at which current starts (V)
    if inductance > 0.0:
        i = current
        forcing, decay = inductive_current_split(
            rotor_speed, i, load, k, r_a, inductance, onset, ap[A_IRATED]
        )
    else:
        i = quasi_static_current(
            rotor_speed, load, k, r_a, onset, ap[A_IRATED], ap[A_PRATED], ap[A_BUSEMF],
            ap[A_XPERW],
        )  # fmt: skip
        forcing, decay = 0.0, 0.0
    torque, electrical, copper, threshold, _ = machine_power_split(
        rotor_speed, i, 0.0, k, r_a, 0.0, v_d
    )
    lever = ratio * g
    # beyond the bus EMF the diodes conduct as at short circuit
    seen = load if abs(k * rotor_speed) <= ap[A_BUSEMF] else 0.0
    damping = lever * lever * k * k / (r_a + seen) * (1.0 + ap[A_MESH])
    damping += ap[A_FC] / ap[A_VS] + ap[A_CV]
    if ap[A_TRANSMITTED] == 0.0:  # the mesh loss on the generator torque alone
        inertance, v2, gen_force, fric_force, fric_loss = absorber_force_terms(
            g, g_slope, g, ap[A_JTOT], xd, ratio, torque, ap[A_MESH], ap[A_FC], ap[A_CV],
            smooth,
        )  # fmt: skip
        mesh = (0.0, 0.0, 0.0, 0.0, 0.0)
    else:
        inertance, v2, gen_force, fric_force, fric_loss = absorber_force_terms(
            g, g_slope, g, ap[A_JTOT], xd, ratio, torque, 0.0, ap[A_FC], ap[A_CV], smooth
        )
        drag_force, drag_loss = gear_drag_terms(g, xd, ap[A_DRAGC], ap[A_DRAGV], smooth)
        fric_force += drag_force
        fric_loss += drag_loss
        mesh = transmitted_mesh_terms(
            g, g_slope, xd, ap[A_JDOWN], ratio, torque, ap[A_MESH], smooth
        )
        # the smoothed signs' slopes (their tanh runs in the plate's velocity) and the drag's
        coulomb = ap[A_DRAGC] + ap[A_MESH] * abs(mesh[3])
        damping += abs(g) * coulomb / ap[A_VS] + g * g * ap[A_DRAGV]
    return (
        inertance, v2 + gen_force + fric_force, electrical, copper, threshold, fric_loss, i,
        forcing, decay, rotor_speed, damping, mesh,
    )  # fmt: skip


Generator = Annotated[TestBenchGenerator | ResistiveGenerator, Field(discriminator="kind")]


class Friction(FrozenModel):
    """Linkage friction at the upper plate: regularised Coulomb plus viscous.

    Coulomb friction ``F_c tanh(x'/v_s)`` is smoothed over ``smoothing_velocity_m_s`` so the
    force stays Lipschitz for a fixed-step integrator; it always dissipates.
    """

    coulomb_force_n: float = Field(0.0, ge=0, description="F_c (N)")
    viscous_coefficient_n_s_per_m: float = Field(0.0, ge=0, description="c_f (N s/m)")
    smoothing_velocity_m_s: float = Field(1e-3, gt=0, description="v_s (m/s)")

    @property
    def is_zero(self) -> bool:
        return self.coulomb_force_n == 0 and self.viscous_coefficient_n_s_per_m == 0

    def force(self, velocity_m_s: ArrayLike) -> FloatArray:
        """Friction force on the upper plate along +x (N); opposes the velocity."""
        v = as_float_array(velocity_m_s, "velocity_m_s")
        return -(
            self.coulomb_force_n * pm.tanh(v / self.smoothing_velocity_m_s)
            + self.viscous_coefficient_n_s_per_m * v
        )


class PhysicalForceModel(FrozenModel):
    """Energy-consistent force (virtual work / Lagrange)."""

    kind: Literal["physical"] = "physical"


class PaperForceModel(FrozenModel):
    """The published model as computed (``docs/physics.md`` §4), not energy-consistent:

    ``force = R_p(x) [J_tot α / η + r T_e(η r ω)]`` with the paper's static ratio
    ``R_p = |g| cot(θ/2)`` (Eq. 5) in place of ``|g|`` and an undocumented factor η = 0.6
    (possibly its 20 %-per-stage loss taken as 1 - 2 x 0.2) dividing the inertial torque and
    scaling the generator speed. Reproduces the published figures within 0.3 %.
    """

    kind: Literal["paper"] = "paper"
    loss_factor: float = Field(0.6, gt=0, le=1, description="η, the undocumented 0.6")


@dataclass(frozen=True)
class AbsorberOutput:
    """Absorber force, its parts and the power ledger for a batch (arrays, SI)."""

    force_n: FloatArray
    """Total force on the upper plate along +x (N) = inertial + velocity-squared +
    generator + friction."""
    inertance_kg: FloatArray
    """Reflected inertance B(x) (kg): ``inertial_force_n = -B x''``."""
    inertial_force_n: FloatArray
    velocity_squared_force_n: FloatArray
    """The Coriolis-like term ``-J_tot g g' x'^2`` (N) (paper mode: its counterpart)."""
    generator_force_n: FloatArray
    """Generator torque reflected to the plate (N)."""
    friction_force_n: FloatArray
    """Gear-mesh loss, the gears' no-load drag and linkage friction (N); with the
    ``"transmitted_torque"`` loss model it depends on the acceleration too."""
    angle_rad: FloatArray
    transmission_rad_per_m: FloatArray
    rotor_speed_rad_s: FloatArray
    generator: GeneratorOutput
    input_power_w: FloatArray
    """Power taken from the driver, ``-force x'`` (W)."""
    kinetic_energy_j: FloatArray
    """Kinetic energy of plate, gears and rotor, ``J_tot ω^2 / 2`` (J)."""
    kinetic_power_w: FloatArray
    """dT/dt = J_tot ω α (W)."""
    friction_loss_w: FloatArray
    """Mesh and linkage friction losses (W), >= 0."""
    energy_consistent: bool
    """False for the paper model: its ledger does not close."""

    @property
    def non_inertial_force_n(self) -> FloatArray:
        """Force without the ``-B x''`` term (N): what a dynamics model adds to ``-B x''``."""
        return self.velocity_squared_force_n + self.generator_force_n + self.friction_force_n

    @property
    def mechanical_force_n(self) -> FloatArray:
        """The paper's 'mechanical force': inertial plus velocity-squared (N)."""
        return self.inertial_force_n + self.velocity_squared_force_n

    @property
    def harvested_power_w(self) -> FloatArray:
        return self.generator.harvested_power_w

    @property
    def ledger_residual_w(self) -> FloatArray:
        """input - dT/dt - harvested - copper - threshold - magnetic - converter - brake -
        friction (W). Zero to round-off for the physical model."""
        g = self.generator
        return (
            self.input_power_w
            - self.kinetic_power_w
            - g.harvested_power_w
            - g.copper_loss_w
            - g.threshold_loss_w
            - g.magnetic_power_w
            - g.converter_loss_w
            - g.brake_loss_w
            - self.friction_loss_w
        )


class RegenerativeAbsorber(FrozenModel):
    """Arm mechanism + epicyclic gear + generator + friction. Defaults: the paper's prototype
    (Table 1, test-bench generator, lossless gears, no friction, physical force model)."""

    mechanism: ArmMechanism = Field(default_factory=prototype_mechanism)
    gear: EpicyclicGear = Field(default_factory=prototype_gear)
    generator: Generator = Field(default_factory=TestBenchGenerator)
    plate_inertia_kg_m2: float = Field(PROTOTYPE_PLATE_INERTIA_KG_M2, ge=0, description="J_CD")
    rotor_inertia_kg_m2: float = Field(PROTOTYPE_ROTOR_INERTIA_KG_M2, ge=0, description="J_G")
    friction: Friction = Field(default_factory=Friction)
    force_model: Annotated[PhysicalForceModel | PaperForceModel, Field(discriminator="kind")] = (
        Field(default_factory=PhysicalForceModel)
    )

    @model_validator(mode="after")
    def _check_transmitted_loss(self) -> RegenerativeAbsorber:
        # the mesh friction shifts the inertance by ±μ J_d g² (μ = 1/η - 1): at μ J_d >= J_tot
        # one branch has none left (a self-locking train), and the car cannot be integrated
        if self.gear.loss_model == "transmitted_torque":
            friction = self.mesh_loss_factor * self.inertia_beyond_first_carrier_kg_m2
            if friction >= self.total_inertia_kg_m2:
                raise ValueError(
                    f"gear: overall efficiency {self.gear.efficiency:.4g} under the "
                    "'transmitted_torque' loss model makes the mesh friction on the inertial "
                    f"torque ({friction:.4g} kg m^2 x the acceleration) exceed the inertia "
                    f"({self.total_inertia_kg_m2:.4g} kg m^2): a self-locking train this model "
                    "does not cover; raise the stage efficiencies"
                )
        return self

    @model_validator(mode="after")
    def _check_paper_mode(self) -> RegenerativeAbsorber:
        if isinstance(self.force_model, PaperForceModel):
            if not isinstance(self.generator, TestBenchGenerator):
                raise ValueError("force_model 'paper' needs the paper's test_bench generator")
            if not self.friction.is_zero:
                raise ValueError("force_model 'paper' has no friction: set friction to zero")
            if self.gear.efficiency != 1.0 or self.gear.drag_at_input != (0.0, 0.0):
                raise ValueError(
                    "force_model 'paper' applies its own loss_factor; gear stage efficiencies "
                    "must be 1 and their drag 0"
                )
        return self

    # -- derived constants -------------------------------------------------------------------
    @property
    def gear_ratio(self) -> float:
        """r = ω_rotor / ω_plate (dimensionless)."""
        return self.gear.ratio

    @property
    def total_inertia_kg_m2(self) -> float:
        """J_tot = J_CD + J_eq + J_G r^2, referred to the bottom plate (kg m^2)."""
        return (
            self.plate_inertia_kg_m2
            + self.gear.equivalent_inertia_kg_m2
            + self.rotor_inertia_kg_m2 * self.gear_ratio * self.gear_ratio
        )

    @property
    def inertia_beyond_first_carrier_kg_m2(self) -> float:
        """The inertia whose torque the teeth carry, referred to the input (kg m^2): the gear
        train and rotor without the plate and the first carrier assembly."""
        return (
            self.total_inertia_kg_m2
            - self.plate_inertia_kg_m2
            - (self.gear.first_carrier_inertia_kg_m2)
        )

    @property
    def mesh_loss_factor(self) -> float:
        """1/η - 1: the mesh-loss torque per unit of reflected generator torque."""
        return 1.0 / self.gear.efficiency - 1.0

    def reflected_mass_kg(self, stroke_m: ArrayLike) -> FloatArray:
        """Physical reflected inertance J_tot g(x)^2 (kg) at the upper plate."""
        g, _ = self.mechanism.transmission(stroke_m)
        return self.total_inertia_kg_m2 * g * g

    def kernel_parameters(self) -> tuple[int, np.ndarray]:
        """(kind, parameter vector in the layout ``A_*``) for the kernel's :func:`rsa_port`;
        rejects what a vehicle simulation cannot run."""
        if isinstance(self.force_model, PaperForceModel):
            raise ValueError(
                "the paper force model is not energy-consistent and cannot drive a vehicle "
                "model; use the physical force model"
            )
        gen = self.generator
        if not isinstance(gen, ResistiveGenerator):
            raise ValueError(
                "the quarter car needs a load-controllable generator (kind 'resistive'); the "
                "test-bench law has no load command (see calibrate_to_test_bench)"
            )
        mech, fr = self.mechanism, self.friction
        params = np.empty(N_RSA_PARAMETERS)
        params[[A_REST, A_TOGGLE, A_FOLD, A_HALFP]] = mech.closure_coefficients
        params[A_XMIN], params[A_XMAX] = mech.stroke_min_m, mech.stroke_max_m
        params[A_RATIO] = self.gear_ratio
        params[A_JTOT] = self.total_inertia_kg_m2
        params[A_MESH] = self.mesh_loss_factor
        params[A_FC] = fr.coulomb_force_n
        params[A_CV] = fr.viscous_coefficient_n_s_per_m
        params[A_VS] = fr.smoothing_velocity_m_s
        params[A_K] = gen.emf_constant_v_s_per_rad
        params[A_RA] = gen.armature_resistance_ohm
        params[A_IND] = gen.inductance_h
        params[A_VD] = gen.threshold_voltage_v
        params[A_IRATED], params[A_PRATED] = gen.kernel_ratings
        conv = gen.converter
        params[A_VMIN] = gen.minimum_input_voltage_v
        params[A_STANDBY] = 0.0 if conv is None else conv.standby_power_w
        params[A_RCONV] = 0.0 if conv is None else conv.conduction_resistance_ohm
        params[A_VSWITCH] = 0.0 if conv is None else conv.switching_loss_v
        params[A_CHARGE] = np.inf if conv is None else conv.charge_power_limit_w
        params[A_BUSEMF] = gen.bus_emf_v
        params[A_XPERW] = gen.pole_pairs * gen.synchronous_inductance_h
        params[A_TRANSMITTED] = float(self.gear.loss_model == "transmitted_torque")
        params[A_JDOWN] = self.inertia_beyond_first_carrier_kg_m2
        params[A_DRAGC], params[A_DRAGV] = self.gear.drag_at_input
        return RSA_KIND, params

    # -- the port ----------------------------------------------------------------------------
    def evaluate(
        self,
        stroke_m: ArrayLike,
        velocity_m_s: ArrayLike,
        acceleration_m_s2: ArrayLike,
        load_resistance_ohm: ArrayLike | None = None,
        current_a: ArrayLike | None = None,
    ) -> AbsorberOutput:
        """Force and power ledger for stroke states (x, x', x'') in m, m/s, m/s^2.

        ``load_resistance_ohm`` (ohm, 0 to inf) is the load command for a resistive generator;
        ``current_a`` the armature current state for a generator with inductance.
        """
        kin = self.mechanism.kinematics(stroke_m, velocity_m_s, acceleration_m_s2)
        v = np.asarray(velocity_m_s, dtype=np.float64)
        a = as_float_array(acceleration_m_s2, "acceleration_m_s2")
        g, g_slope = kin.transmission_rad_per_m, kin.transmission_slope_rad_per_m2
        omega, alpha = kin.angular_velocity_rad_s, kin.angular_acceleration_rad_s2
        j_tot, ratio = self.total_inertia_kg_m2, self.gear_ratio
        paper = isinstance(self.force_model, PaperForceModel)

        if paper:
            eta = self.force_model.loss_factor
            lever = -self.mechanism.paper_force_ratio(stroke_m)  # plays the role of g (< 0)
            inertia_gain = j_tot / eta
            rotor_speed = eta * ratio * omega
        else:
            lever = g
            inertia_gain = j_tot
            rotor_speed = ratio * omega

        gen = self._generator_output(rotor_speed, load_resistance_ohm, current_a)
        friction = self.friction
        transmitted = self.gear.loss_model == "transmitted_torque"
        inertance, velocity_squared, generator_force, friction_force, friction_loss = (
            absorber_force_terms(
                g,
                g_slope,
                lever,
                inertia_gain,
                v,
                ratio,
                gen.torque_nm,
                0.0 if transmitted else self.mesh_loss_factor,
                friction.coulomb_force_n,
                friction.viscous_coefficient_n_s_per_m,
                smoothed_sign(v, friction.smoothing_velocity_m_s),
            )
        )
        if transmitted:  # the mesh friction on the torque the teeth carry, and the drag
            vs = friction.smoothing_velocity_m_s
            drag_force, drag_loss = gear_drag_terms(
                g, v, *self.gear.drag_at_input, smoothed_sign(v, vs)
            )
            carried = self.inertia_beyond_first_carrier_kg_m2 * alpha + ratio * gen.torque_nm
            mesh_torque = self.mesh_loss_factor * np.sign(g) * pm.tanh(v / vs) * np.abs(carried)
            friction_force = friction_force + drag_force - g * mesh_torque
            friction_loss = friction_loss + drag_loss + mesh_torque * omega
        inertial = -inertance * a
        force = inertial + velocity_squared + generator_force + friction_force
        return AbsorberOutput(
            force_n=force,
            inertance_kg=inertance,
            inertial_force_n=inertial,
            velocity_squared_force_n=velocity_squared,
            generator_force_n=generator_force,
            friction_force_n=friction_force,
            angle_rad=kin.angle_rad,
            transmission_rad_per_m=g,
            rotor_speed_rad_s=rotor_speed,
            generator=gen,
            input_power_w=-force * v,
            kinetic_energy_j=0.5 * j_tot * omega * omega,
            kinetic_power_w=j_tot * omega * alpha,
            friction_loss_w=friction_loss,
            energy_consistent=not paper,
        )

    def _generator_output(
        self,
        rotor_speed: FloatArray,
        load_resistance_ohm: ArrayLike | None,
        current_a: ArrayLike | None,
    ) -> GeneratorOutput:
        if isinstance(self.generator, TestBenchGenerator):
            if current_a is not None:
                raise ValueError("current_a is a state only for a resistive generator")
            return self.generator.evaluate(rotor_speed, load_resistance_ohm)
        if load_resistance_ohm is None:
            raise ValueError("a resistive generator needs load_resistance_ohm (ohm)")
        return self.generator.evaluate(rotor_speed, load_resistance_ohm, current_a)
