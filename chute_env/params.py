"""Physical parameters of the Mars environment and the Mars Pathfinder (MPF) descent vehicle.

Every value is SI (angles in degrees only where the name says ``_deg``) and carries its source:
Table 2, Sec. II-C, Eq. 9 etc. refer to Trovarelli & Mooij, AIAA 2019-0665.  The dataclasses are
frozen and validated at construction; :func:`pack` turns them into the flat float64 array that
the compiled kernel reads (see ``chute_env.physics.layout`` for the index of each entry).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace
from typing import Any

import numpy as np

from chute_env.physics import layout as L
from chute_env.validation import check_number

STANDARD_GRAVITY_M_S2 = 9.80665  # for Isp in seconds (ISO 80000-3)
ZERO_CELSIUS_K = 273.1  # Eq. 9's T + 273.1
# the highest altitude an atmosphere is read at: the highest canopy (20 km) and the wind
# table's margin above it (chute_env.envs.core.WIND_TABLE_MARGIN_M)
ATMOSPHERE_TOP_M = 20500.0


def check_fields(obj: Any, prefix: str, low: float, high: float = math.inf, *,
                 names: tuple[str, ...] = (), low_open: bool = False) -> None:
    """The fields ``names`` of a dataclass (all of them when empty) must be finite numbers in
    [low, high] (``(low, high]`` with ``low_open``); an error names ``prefix.field``."""
    for name in names or tuple(f.name for f in fields(obj)):
        check_number(f"{prefix}.{name}", getattr(obj, name), low, high, low_open=low_open)


@dataclass(frozen=True)
class MarsAtmosphere:
    """NASA Glenn Mars atmosphere (Eq. 9) and inverse-square gravity (Eq. 11).

    p [kPa] = p0 * exp(-decay * h); T [deg C] = c0 + slope * h (two layers split at 7000 m);
    rho [kg/m^3] = p / (gas_constant * (T + 273.1)).
    """

    pressure_ref_kpa: float = 0.699  # Eq. 9
    pressure_decay_1_m: float = 0.00009  # Eq. 9
    temp_upper_c: float = -23.4  # Eq. 9, h > 7000 m
    temp_upper_slope_c_m: float = -0.00222  # Eq. 9
    temp_lower_c: float = -31.0  # Eq. 9, h < 7000 m
    temp_lower_slope_c_m: float = -0.000998  # Eq. 9
    layer_altitude_m: float = 7000.0  # Eq. 9
    gas_constant_kj_kg_k: float = 0.1921  # Eq. 9 (CO2 specific gas constant, kJ/(kg K))
    mu_m3_s2: float = 4.282837e13  # Eq. 11
    radius_m: float = 3389.5e3  # Eq. 11

    def __post_init__(self) -> None:
        check_fields(self, "MarsAtmosphere", 0.0, low_open=True, names=(
            "pressure_ref_kpa", "gas_constant_kj_kg_k", "mu_m3_s2", "radius_m"))
        # a scale height of at least 1 km (Mars's is about 11 km: 9e-5 1/m), so that the density
        # stays a positive number up to the top of the flown altitudes
        check_fields(self, "MarsAtmosphere", 0.0, 1e-3, names=("pressure_decay_1_m",))
        check_fields(self, "MarsAtmosphere", 0.0, names=("layer_altitude_m",))
        check_fields(self, "MarsAtmosphere", -math.inf, names=(
            "temp_upper_c", "temp_upper_slope_c_m", "temp_lower_c", "temp_lower_slope_c_m"))
        top = ATMOSPHERE_TOP_M
        layers = (("temp_lower_c", "temp_lower_slope_c_m", 0.0, min(self.layer_altitude_m, top)),
                  ("temp_upper_c", "temp_upper_slope_c_m", min(self.layer_altitude_m, top), top))
        for base, slope, low_m, high_m in layers:  # linear in each layer: its ends bound it
            for h in (low_m, high_m):
                kelvin = getattr(self, base) + getattr(self, slope) * h + ZERO_CELSIUS_K
                if kelvin <= 0.0:
                    raise ValueError(f"MarsAtmosphere.{base} and {slope} make the temperature "
                                     f"{kelvin - ZERO_CELSIUS_K:.6g} deg C at {h:g} m, at or "
                                     f"below absolute zero (the density must be positive from "
                                     f"0 to {top:g} m)")


@dataclass(frozen=True)
class Parachute:
    """MPF disk-gap-band parachute (Table 2) and its linearised aerodynamics (Sec. IV, Eq. 13)."""

    diameter_m: float = 12.74  # Table 2, D0
    reference_area_m2: float = 127.48  # Table 2, Sref
    porosity: float = 0.2  # Table 2, p_can
    suspension_length_m: float = 21.65  # Table 2, L_sus
    suspension_half_cone_deg: float = 17.37  # Table 2, Phi_sus
    mass_kg: float = 16.1  # Table 2, m_pc (canopy 13.8 + lines 2.3)
    inertia_kg_m2: float = 276.16  # Table 2, I_pc,XB
    cd0: float = 0.3449  # Sec. IV, C_D,0
    kcl_1_rad: float = 0.4414  # Sec. IV, k_CL
    kcm_1_rad: float = -0.7212  # Sec. IV, k_Cm

    def __post_init__(self) -> None:
        check_fields(self, "Parachute", 0.0, low_open=True, names=(
            "diameter_m", "reference_area_m2", "suspension_length_m", "mass_kg", "inertia_kg_m2",
            "cd0"))
        check_fields(self, "Parachute", -math.inf, names=("kcl_1_rad", "kcm_1_rad"))
        check_number("Parachute.porosity", self.porosity, 0.0, 0.5, high_open=True)
        check_number("Parachute.suspension_half_cone_deg", self.suspension_half_cone_deg, 0.0,
                     90.0, high_open=True)

    @property
    def radius_m(self) -> float:
        return 0.5 * self.diameter_m

    @property
    def hinge_distance_m(self) -> float:
        """Canopy COM to riser hinge: projection of the suspension lines on the axis (Sec. II-C)."""
        return self.suspension_length_m * math.cos(math.radians(self.suspension_half_cone_deg))

    @property
    def added_mass_factor(self) -> float:
        """k_a of Eq. 2 (porosity correction of the hemispherical added air mass)."""
        p = self.porosity
        return 1.068 * (1.0 - 1.465 * p - 0.25975 * p**2 + 1.2626 * p**3)

    @property
    def added_volume_m3(self) -> float:
        """m_a / rho of Eq. 1: (2/3) pi (D0/2)^3 k_a."""
        return 2.0 / 3.0 * math.pi * self.radius_m**3 * self.added_mass_factor

    def added_mass_kg(self, density_kg_m3: float) -> float:
        """Eq. 1: the air mass inside the hemispherical canopy."""
        return self.added_volume_m3 * density_kg_m3

    def added_inertia_kg_m2(self, density_kg_m3: float, arm_m: float = 0.0) -> float:
        """Eq. 3: (2/5) m_a (D0/2)^2 + m_a * arm^2 (arm = 0 about the canopy's own COM)."""
        m_a = self.added_mass_kg(density_kg_m3)
        return 0.4 * m_a * self.radius_m**2 + m_a * arm_m**2


@dataclass(frozen=True)
class Backshell:
    mass_kg: float = 59.8  # Table 2, m_bs (wall 56.9 + plate 2.9)
    inertia_kg_m2: float = 28.7  # Table 2, I_bs,XB
    upper_hinge_m: float = 0.5  # Sec. II-C: COM 0.5 m below the upper hinge
    lower_hinge_m: float = 1.0  # Sec. II-C: COM 1 m above the lower hinge

    def __post_init__(self) -> None:
        check_fields(self, "Backshell", 0.0, low_open=True, names=("mass_kg", "inertia_kg_m2"))
        check_fields(self, "Backshell", 0.0, names=("upper_hinge_m", "lower_hinge_m"))


@dataclass(frozen=True)
class Payload:
    mass_kg: float = 287.8  # Table 2, m_pl
    inertia_kg_m2: float = 460.48  # Table 2, I_pl,XB
    hinge_m: float = 2.0  # Sec. II-C: COM 2 m below its hinge

    def __post_init__(self) -> None:
        check_fields(self, "Payload", 0.0, low_open=True, names=("mass_kg", "inertia_kg_m2"))
        check_fields(self, "Payload", 0.0, names=("hinge_m",))


@dataclass(frozen=True)
class Risers:
    """Massless spring risers (Eq. 8).  Defaults: Table 6 closed-loop vehicle (5 m / 5 m)."""

    upper_length_m: float = 5.0  # Table 6 (Table 5: 0 m), L_r,pc-bs
    lower_length_m: float = 5.0  # Tables 5 and 6, L_r,bs-pl
    stiffness_n_m: float = 200_000.0  # Sec. II-C, k_a = k_b
    tension_only: bool = False  # False: bilateral springs as in the paper

    def __post_init__(self) -> None:
        check_fields(self, "Risers", 0.0, names=("upper_length_m", "lower_length_m"))
        check_fields(self, "Risers", 0.0, low_open=True, names=("stiffness_n_m",))
        if not isinstance(self.tension_only, bool):
            raise ValueError(f"Risers.tension_only must be a bool, got {self.tension_only!r}")


@dataclass(frozen=True)
class Thrusters:
    """Backshell lateral hydrazine thrusters (Sec. V-B)."""

    max_thrust_n: float = 500.0  # Sec. V-B, T_max
    # Not given by the paper: 230 s is a typical monopropellant hydrazine Isp for 440 N-class
    # thrusters (range 220-235 s).  The paper's 0.9 kg / 7.1 kg imply 235 s / 262 s.
    isp_s: float = 230.0

    def __post_init__(self) -> None:
        check_fields(self, "Thrusters", 0.0, low_open=True, names=("max_thrust_n", "isp_s"))

    def propellant_kg(self, impulse_n_s: float) -> float:
        """Rocket equation for small burns: m = I / (Isp g0)."""
        return impulse_n_s / (self.isp_s * STANDARD_GRAVITY_M_S2)


@dataclass(frozen=True)
class Vehicle:
    """The parachute-backshell-payload system, plus the model options of the multibody."""

    parachute: Parachute = field(default_factory=Parachute)
    backshell: Backshell = field(default_factory=Backshell)
    payload: Payload = field(default_factory=Payload)
    risers: Risers = field(default_factory=Risers)
    thrusters: Thrusters = field(default_factory=Thrusters)
    atmosphere: MarsAtmosphere = field(default_factory=MarsAtmosphere)
    # Rigid-body COM distances (Table 2): parachute-backshell and backshell-payload.
    rigid_pc_bs_m: float = 20.66  # Table 2, D_pc-bs
    rigid_bs_pl_m: float = 5.0  # Table 2, D_bs-pl
    # Where the parachute's aerodynamic force acts, measured from the canopy COM on the side away
    # from the risers (NOTES: z_COP = l1a reproduces Figs. 3, 6, 7).  None: the hinge distance.
    force_point_m: float | None = None
    # True: airspeed at the force point including omega x r (stable, the default).
    # False: airspeed at the canopy COM (Eq. 6 as printed: negatively damped pitch mode).
    airspeed_at_force_point: bool = True
    aerodynamics: bool = True  # False: no drag, lift, moment or added mass (verification)
    gravity: bool = True  # False: no gravity (verification)

    def __post_init__(self) -> None:
        components = (("parachute", Parachute), ("backshell", Backshell), ("payload", Payload),
                      ("risers", Risers), ("thrusters", Thrusters), ("atmosphere", MarsAtmosphere))
        for name, kind in components:  # dataclasses.replace passes a component of any type
            if not isinstance(getattr(self, name), kind):
                raise ValueError(f"Vehicle.{name} must be a chute_env.params.{kind.__name__}, "
                                 f"got {getattr(self, name)!r}")
        check_fields(self, "Vehicle", 0.0, low_open=True, names=("rigid_pc_bs_m", "rigid_bs_pl_m"))
        if self.force_point_m is not None:
            check_fields(self, "Vehicle", 0.0, names=("force_point_m",))
        for name in ("airspeed_at_force_point", "aerodynamics", "gravity"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"Vehicle.{name} must be a bool, got {getattr(self, name)!r}")

    @property
    def cop_distance_m(self) -> float:
        return self.parachute.hinge_distance_m if self.force_point_m is None else self.force_point_m

    # --- Rigid-body reduction (Sec. IV) -------------------------------------------------------
    @property
    def total_mass_kg(self) -> float:
        return self.parachute.mass_kg + self.backshell.mass_kg + self.payload.mass_kg

    @property
    def rigid_arms_m(self) -> tuple[float, float, float]:
        """Distances above the system COM of parachute, backshell and payload COMs (Table 2)."""
        masses = (self.parachute.mass_kg, self.backshell.mass_kg, self.payload.mass_kg)
        below_canopy = (0.0, self.rigid_pc_bs_m, self.rigid_pc_bs_m + self.rigid_bs_pl_m)
        com_below = sum(m * d for m, d in zip(masses, below_canopy)) / sum(masses)
        return tuple(com_below - d for d in below_canopy)  # type: ignore[return-value]

    @property
    def rigid_inertia_kg_m2(self) -> float:
        """sum(I_i + m_i d_i^2) about the system COM, without the added inertia."""
        bodies = (self.parachute, self.backshell, self.payload)
        return sum(b.inertia_kg_m2 + b.mass_kg * d**2 for b, d in zip(bodies, self.rigid_arms_m))

    def with_risers(self, upper_length_m: float, lower_length_m: float) -> Vehicle:
        return replace(self, risers=replace(self.risers, upper_length_m=upper_length_m,
                                            lower_length_m=lower_length_m))


# The components a vehicle override may change (the model options stay the env's own)
VEHICLE_COMPONENTS = ("parachute", "backshell", "payload", "risers", "thrusters")
# A vehicle override's number: within these factors of the MPF's, the range python -m
# eval.divergence flies (issue 31 item 7), one override at a time at the dispersions' corners.
# Measured there at the largest accepted step: canopy drag x 0.8, canopy mass x 1.5 and the
# upper riser x 0.6 diverge (density and drag 0.7, mass 0.8); x 0.85, 1.25 and 0.7 fly.
VEHICLE_FACTORS = (0.5, 2.0)
VEHICLE_FIELD_FACTORS = {("parachute", "cd0"): (0.85, 2.0),
                         ("parachute", "mass_kg"): (0.5, 1.25),
                         ("risers", "upper_length_m"): (0.7, 2.0)}
MPF = Vehicle()


def vehicle_factors(component: str, name: str) -> tuple[float, float]:
    """The factors of the MPF's number a vehicle override of ``component.name`` may take."""
    return VEHICLE_FIELD_FACTORS.get((component, name), VEHICLE_FACTORS)


def vehicle_from_dict(overrides: dict, base: Vehicle | None = None) -> Vehicle:
    """``base`` (default: the MPF vehicle) with the numbers of ``overrides`` replaced, e.g.
    ``{"parachute": {"cd0": 0.31, "mass_kg": 20.0}, "risers": {"upper_length_m": 6.0}}``: the
    JSON form of a vehicle, so suite files and the evaluation can name a model variant.  Each
    number within :func:`vehicle_factors` of the MPF's.  Each error names the field
    (``vehicle.parachute.cd0``), the value and what is allowed."""
    vehicle = base or Vehicle()
    if not isinstance(overrides, dict):
        raise ValueError(f"vehicle must be a dict of components {list(VEHICLE_COMPONENTS)}, "
                         f"got {overrides!r}")
    for component, values in overrides.items():
        if component not in VEHICLE_COMPONENTS:
            raise ValueError(f"vehicle.{component}: unknown component; allowed: "
                             f"{list(VEHICLE_COMPONENTS)}")
        current = getattr(vehicle, component)
        allowed = [f.name for f in fields(current) if f.type in ("float", float)]
        if not isinstance(values, dict):
            raise ValueError(f"vehicle.{component} must be a dict of {allowed}, got {values!r}")
        numbers = {}
        for name, value in values.items():
            where = f"vehicle.{component}.{name}"
            if name not in allowed:
                raise ValueError(f"{where}: unknown field; allowed: {allowed}")
            numbers[name] = check_number(where, value)
        try:
            updated = replace(current, **numbers)
        except ValueError as error:
            raise ValueError(f"vehicle.{component}: {error}") from None
        for name, value in numbers.items():
            check_vehicle_number(component, name, value)
        vehicle = replace(vehicle, **{component: updated})
    return vehicle


def check_vehicle_number(component: str, name: str, value: float) -> None:
    """``vehicle.component.name`` within :func:`vehicle_factors` of the MPF's number; a
    ValueError naming the field, the value and the range otherwise."""
    mpf = getattr(getattr(MPF, component), name)
    factors = vehicle_factors(component, name)
    low, high = sorted(factor * mpf for factor in factors)
    if not low <= value <= high:
        raise ValueError(f"vehicle.{component}.{name} must be a number in [{low:.6g}, "
                         f"{high:.6g}] ({factors[0]:g}-{factors[1]:g} x the MPF's "
                         f"{mpf:g}), got {value!r}")


# The allowed scale factors of a Dispersion.  Mars EDL Monte Carlo spreads are well inside them
# (density and C_D +-10-15 %, mass +-2-3 % at 3 sigma: chute_env.distributions).  Measured
# (python -m eval.divergence, issue 31 item 7): a mass below 0.8 stiffens the riser modes (as
# 1 / sqrt(mass)) until the default step (0.25 of the limit) is refused at 0.28 x sqrt(mass), and
# density and drag at 0.5 or 1.5 with the strongest validated winds diverge from 0.27 of the
# limit (0.7 and 1.3: 0.285, simulator.STABILITY_MARGIN).  Thrust and Isp leave the step alone.
DISPERSION_RANGES = {"density": (0.7, 1.3), "drag": (0.7, 1.3), "mass": (0.8, 1.2),
                     "thrust": (0.5, 1.5), "isp": (0.5, 1.5)}


@dataclass(frozen=True)
class Dispersion:
    """Multiplicative scale factors of one episode (Mars EDL Monte Carlo practice)."""

    density: float = 1.0
    drag: float = 1.0  # scales C_D, C_L and C_m together (canopy aerodynamic performance)
    mass: float = 1.0  # scales all three body masses and inertias
    thrust: float = 1.0
    isp: float = 1.0

    def __post_init__(self) -> None:
        for name, (low, high) in DISPERSION_RANGES.items():
            check_fields(self, "Dispersion", low, high, names=(name,))

    def apply(self, vehicle: Vehicle) -> Vehicle:
        def scaled(body, mass_name="mass_kg", inertia_name="inertia_kg_m2"):
            return replace(body, **{mass_name: getattr(body, mass_name) * self.mass,
                                    inertia_name: getattr(body, inertia_name) * self.mass})

        return replace(
            vehicle,
            parachute=scaled(vehicle.parachute),
            backshell=scaled(vehicle.backshell),
            payload=scaled(vehicle.payload),
            thrusters=replace(vehicle.thrusters,
                              max_thrust_n=vehicle.thrusters.max_thrust_n * self.thrust,
                              isp_s=vehicle.thrusters.isp_s * self.isp),
        )


def pack(vehicle: Vehicle, density_scale: float = 1.0, aero_scale: float = 1.0) -> np.ndarray:
    """The flat float64 parameter vector of the compiled kernel (layout in ``physics.layout``)."""
    pc, bs, pl, r, atm = (vehicle.parachute, vehicle.backshell, vehicle.payload,
                          vehicle.risers, vehicle.atmosphere)
    p = np.zeros(L.N_PARAMS)
    p[L.M1], p[L.I1] = pc.mass_kg, pc.inertia_kg_m2
    p[L.M2], p[L.I2] = bs.mass_kg, bs.inertia_kg_m2
    p[L.M3], p[L.I3] = pl.mass_kg, pl.inertia_kg_m2
    p[L.L1A], p[L.L2A], p[L.L2B], p[L.L3B] = (pc.hinge_distance_m, bs.upper_hinge_m,
                                              bs.lower_hinge_m, pl.hinge_m)
    p[L.K_A] = p[L.K_B] = r.stiffness_n_m
    p[L.LEN_A], p[L.LEN_B] = r.upper_length_m, r.lower_length_m
    p[L.TENSION_ONLY] = float(r.tension_only)
    p[L.SREF], p[L.D0] = pc.reference_area_m2, pc.diameter_m
    p[L.Z_COP] = vehicle.cop_distance_m
    p[L.ADDED_VOLUME] = pc.added_volume_m3
    p[L.ADDED_RADIUS2] = 0.4 * pc.radius_m**2
    p[L.MU], p[L.R_MARS] = atm.mu_m3_s2, atm.radius_m
    p[L.DENSITY_SCALE], p[L.AERO_SCALE] = density_scale, aero_scale
    p[L.AIRSPEED_AT_POINT] = float(vehicle.airspeed_at_force_point)
    p[L.AERO_ON], p[L.GRAVITY_ON] = float(vehicle.aerodynamics), float(vehicle.gravity)
    p[L.P0], p[L.P_DECAY] = atm.pressure_ref_kpa, atm.pressure_decay_1_m
    p[L.T_UP0], p[L.T_UP_SLOPE] = atm.temp_upper_c, atm.temp_upper_slope_c_m
    p[L.T_LO0], p[L.T_LO_SLOPE] = atm.temp_lower_c, atm.temp_lower_slope_c_m
    p[L.T_SWITCH], p[L.GAS_R] = atm.layer_altitude_m, atm.gas_constant_kj_kg_k
    arm_pc, arm_bs, _ = vehicle.rigid_arms_m
    p[L.RB_MASS], p[L.RB_INERTIA] = vehicle.total_mass_kg, vehicle.rigid_inertia_kg_m2
    p[L.RB_ARM_PC], p[L.RB_ARM_BS] = arm_pc, arm_bs
    return p
