"""Parameter sets of the 35-DOF spatial car (tti_vehicle3d.py), as data with their sources.

All values are WHOLE-CAR published values in SI units, per component:

- masses and inertias: one carbody, ONE bogie frame, ONE wheelset (both wheels and the axle),
  about the body's centre of gravity and its x (roll), y (pitch / spin) and z (yaw) axes;
- primary stiffness / damping in x, y, z: ONE axle box (one wheel, one side);
- secondary stiffness / damping in x, y, z: ONE bogie side (one air spring);
- yaw damper: ONE damper (one per bogie side), longitudinal;
- anti-roll bar: ONE bar per bogie, a torsional spring between carbody roll and bogie roll;
- lateral half spans are distances from the car's centre plane; heights are above the top of
  the rail, so a larger height is higher (the model's z points down).

The vertical-plane values (masses, pitch inertias, vertical suspension, l_c, l_t, wheel radius)
are those of the 2D set of the same name (tti_vehicle_params.py), taken from there so that the
3D car reduces to the 2D one exactly; `Vehicle3DParams.to_2d()` returns them.
"""
from __future__ import annotations

from dataclasses import dataclass, fields, replace

from tti_vehicle_params import PARAMETER_SETS as PARAMETER_SETS_2D
from tti_vehicle_params import VehicleParams


@dataclass(frozen=True)
class Vehicle3DParams:
    """Published whole-car values of one car for the spatial model (module docstring: what each
    value describes)."""

    # masses and inertias
    carbody_mass: float             # [kg]
    carbody_roll_inertia: float     # about x [kg.m2]
    carbody_pitch_inertia: float    # about y [kg.m2]
    carbody_yaw_inertia: float      # about z [kg.m2]
    bogie_mass: float               # one bogie frame [kg]
    bogie_roll_inertia: float       # [kg.m2]
    bogie_pitch_inertia: float      # [kg.m2]
    bogie_yaw_inertia: float        # [kg.m2]
    wheelset_mass: float            # one wheelset [kg]
    wheelset_roll_inertia: float    # about x [kg.m2]
    wheelset_spin_inertia: float    # about the axle (y) [kg.m2]
    wheelset_yaw_inertia: float     # about z [kg.m2]
    # primary suspension, per axle box
    primary_stiffness_x: float      # longitudinal [N/m]
    primary_stiffness_y: float      # lateral [N/m]
    primary_stiffness_z: float      # vertical [N/m]
    primary_damping_x: float        # [N.s/m]
    primary_damping_y: float        # [N.s/m]
    primary_damping_z: float        # [N.s/m]
    # secondary suspension, per bogie side (one air spring; its lateral damper)
    secondary_stiffness_x: float    # [N/m]
    secondary_stiffness_y: float    # [N/m]
    secondary_stiffness_z: float    # [N/m]
    secondary_damping_x: float      # [N.s/m]
    secondary_damping_y: float      # [N.s/m]
    secondary_damping_z: float      # [N.s/m]
    yaw_damper_damping: float       # one yaw damper, longitudinal, carbody-bogie [N.s/m]
    anti_roll_stiffness: float      # one anti-roll bar per bogie [N.m/rad]
    # longitudinal geometry
    bogie_half_spacing: float       # l_c, half the bogie pivot distance [m]
    axle_half_spacing: float        # l_t, half the bogie wheelbase [m]
    # lateral geometry (half spans from the car's centre plane)
    primary_half_span: float        # d_w, axle-box springs [m]
    secondary_half_span: float      # d_s, air springs (and their dampers) [m]
    yaw_damper_half_span: float     # d_y, yaw dampers [m]
    contact_half_span: float        # e_0, half the lateral distance of the nominal contact points [m]
    # heights above the top of the rail
    carbody_cg_height: float        # H_c [m]
    bogie_cg_height: float          # H_t [m]
    secondary_height: float         # H_s, plane of the secondary suspension [m]
    primary_height: float           # H_p, plane of the primary suspension [m]
    wheel_radius: float             # r_0, nominal rolling radius = height of the axle [m]

    def as_dict(self) -> dict[str, float]:
        return {f.name: getattr(self, f.name) for f in fields(self)}

    def to_2d(self) -> VehicleParams:
        """The 2D car (tti_vehicle_params.VehicleParams) of the vertical-plane values."""
        return VehicleParams(**{two: getattr(self, three) for three, two in VERTICAL_FIELDS.items()})

    def with_changes(self, **changes) -> "Vehicle3DParams":
        return replace(self, **changes)


FIELD_NAMES_3D = tuple(f.name for f in fields(Vehicle3DParams))

# The vertical-plane fields: 3D name -> 2D name (tti_vehicle_params.VehicleParams)
VERTICAL_FIELDS = {
    "carbody_mass": "carbody_mass", "carbody_pitch_inertia": "carbody_pitch_inertia",
    "bogie_mass": "bogie_mass", "bogie_pitch_inertia": "bogie_pitch_inertia",
    "wheelset_mass": "wheelset_mass",
    "primary_stiffness_z": "primary_stiffness", "primary_damping_z": "primary_damping",
    "secondary_stiffness_z": "secondary_stiffness", "secondary_damping_z": "secondary_damping",
    "bogie_half_spacing": "bogie_half_spacing", "axle_half_spacing": "axle_half_spacing",
    "wheel_radius": "wheel_radius",
}


def _vertical_plane(name: str) -> dict[str, float]:
    """The vertical-plane values of the 2D set `name`, under their 3D names."""
    p = PARAMETER_SETS_2D[name]
    return {three: getattr(p, two) for three, two in VERTICAL_FIELDS.items()}


# References (keys used in SOURCES_3D)
REFERENCES = {
    "Goicolea2014": "J. M. Goicolea (2014), Simplified mechanical description of AVE S-103 "
                    "(ICE3 / Velaro E) high speed train, UPM, https://oa.upm.es/43946/ (intermediate "
                    "coach, per axle box / per air spring; via the 2D set CRH3 of tti_vehicle_params.py)",
    "HuoDai2019": "F. Huo, H. Dai (2019), Formulation of a linearized model for vehicle-track "
                  "interactions, Shock and Vibration 2019:2015465, Table 1 (SWJTU 3D high-speed "
                  "EMU model, CRH2-family geometry, per axle box / per air spring)",
    "MPE2019": "Numerical investigation into the critical speed and frequency of the hunting "
               "motion in railway vehicle system, Mathematical Problems in Engineering "
               "2019:7163732, Table 2 (high-speed vehicle, l_c = 8.75 m, l_t = 1.25 m)",
}

# Huo & Dai's carbody and wheelset, used for shape ratios (their masses differ from the Velaro's)
_HD_CARBODY_MASS, _HD_CARBODY_ROLL, _HD_CARBODY_PITCH, _HD_CARBODY_YAW = 34500.0, 124304.0, 1560400.0, 1521000.0
_HD_WHEELSET_MASS, _HD_WHEELSET_ROLL, _HD_WHEELSET_SPIN, _HD_WHEELSET_YAW = 2200.0, 730.0, 84.0, 990.0
# MPE 2019's vertical distances: carbody CG above the secondary suspension, secondary suspension
# above the bogie CG, bogie CG above the wheelset centre [m]
_MPE_CARBODY_ABOVE_SECONDARY, _MPE_SECONDARY_ABOVE_BOGIE, _MPE_BOGIE_ABOVE_AXLE = 0.852, 0.162, 0.148

_v = _vertical_plane("CRH3")
_r0 = _v["wheel_radius"]
_mw_ratio = _v["wheelset_mass"] / _HD_WHEELSET_MASS

PARAMETER_SETS_3D: dict[str, Vehicle3DParams] = {
    # CRH3 (Velaro CN) type. The vertical plane is the Velaro E intermediate coach of the 2D set;
    # what no Velaro/CRH3 table we could find publishes is taken from the two Chinese 3D tables
    # above, with the rule written beside each value (SOURCES_3D says which value comes from where).
    "CRH3": Vehicle3DParams(
        **_v,
        # roll: Huo & Dai's carbody roll radius of gyration (1.90 m) on the 47.8 t carbody;
        # yaw: Huo & Dai's yaw/pitch ratio (0.975) on the published Velaro pitch inertia
        carbody_roll_inertia=_HD_CARBODY_ROLL / _HD_CARBODY_MASS * _v["carbody_mass"],
        carbody_yaw_inertia=_HD_CARBODY_YAW / _HD_CARBODY_PITCH * _v["carbody_pitch_inertia"],
        # Huo & Dai's bogie frame has the Velaro's mass (3.5 t): their inertias unchanged
        bogie_roll_inertia=2522.0,
        bogie_yaw_inertia=3100.0,
        # Huo & Dai's wheelset radii of gyration on the 1.8 t Velaro wheelset
        wheelset_roll_inertia=_HD_WHEELSET_ROLL * _mw_ratio,
        wheelset_spin_inertia=_HD_WHEELSET_SPIN * _mw_ratio,
        wheelset_yaw_inertia=_HD_WHEELSET_YAW * _mw_ratio,
        primary_stiffness_x=11.68e6,
        primary_stiffness_y=7.40e6,
        primary_damping_x=0.0,       # none published (rubber/coil primary, no lateral dampers)
        primary_damping_y=0.0,
        secondary_stiffness_x=0.179e6,
        secondary_stiffness_y=0.179e6,
        secondary_damping_x=0.0,     # none published
        secondary_damping_y=54.8e3,
        yaw_damper_damping=300e3,    # MPE 2019 first-stage (pre-blow-off) damping, linear here
        anti_roll_stiffness=0.0,     # the CRH3 bogie has a bar; no stiffness published: off
        primary_half_span=1.0,
        secondary_half_span=1.23,
        yaw_damper_half_span=1.35,
        contact_half_span=0.7465,    # 1493 mm nominal rolling-circle distance
        primary_height=_r0,          # primary forces act at the axle height
        bogie_cg_height=_r0 + _MPE_BOGIE_ABOVE_AXLE,
        secondary_height=_r0 + _MPE_BOGIE_ABOVE_AXLE + _MPE_SECONDARY_ABOVE_BOGIE,
        carbody_cg_height=(_r0 + _MPE_BOGIE_ABOVE_AXLE + _MPE_SECONDARY_ABOVE_BOGIE
                           + _MPE_CARBODY_ABOVE_SECONDARY),
    ),
}

# CRH2 (CRH380A / Shinkansen E2 lineage). The 2D set CRH2 is Huo & Dai's Table 1, so their
# 3D table gives this car's roll and yaw inertias and its lateral suspension directly (the
# values the CRH3 set above takes over). Neither the E2 nor the CRH2 lateral suspension is
# published elsewhere that we could find: what Huo & Dai do not give (yaw damper, lateral
# spans, heights) is MPE 2019's, whose vehicle has the CRH2 geometry (l_c = 8.75 m,
# l_t = 1.25 m); a comparable set, not the CRH2's own (SOURCES_3D, docs/3d.md).
_v2 = _vertical_plane("CRH2")
_r2 = _v2["wheel_radius"]
PARAMETER_SETS_3D["CRH2"] = Vehicle3DParams(
    **_v2,
    carbody_roll_inertia=_HD_CARBODY_ROLL,
    carbody_yaw_inertia=_HD_CARBODY_YAW,
    bogie_roll_inertia=2522.0,
    bogie_yaw_inertia=3100.0,
    wheelset_roll_inertia=_HD_WHEELSET_ROLL,
    wheelset_spin_inertia=_HD_WHEELSET_SPIN,
    wheelset_yaw_inertia=_HD_WHEELSET_YAW,
    primary_stiffness_x=11.68e6,
    primary_stiffness_y=7.40e6,
    primary_damping_x=0.0,       # none published (as CRH3)
    primary_damping_y=0.0,
    secondary_stiffness_x=0.179e6,
    secondary_stiffness_y=0.179e6,
    secondary_damping_x=0.0,     # none published
    secondary_damping_y=54.8e3,
    yaw_damper_damping=300e3,    # MPE 2019 first-stage damping, linear here (as CRH3)
    anti_roll_stiffness=0.0,     # not published for CRH2: off, element kept
    primary_half_span=1.0,
    secondary_half_span=1.23,
    yaw_damper_half_span=1.35,
    contact_half_span=0.7465,    # 1493 mm nominal rolling-circle distance (standard gauge)
    primary_height=_r2,
    bogie_cg_height=_r2 + _MPE_BOGIE_ABOVE_AXLE,
    secondary_height=_r2 + _MPE_BOGIE_ABOVE_AXLE + _MPE_SECONDARY_ABOVE_BOGIE,
    carbody_cg_height=_r2 + _MPE_BOGIE_ABOVE_AXLE + _MPE_SECONDARY_ABOVE_BOGIE
    + _MPE_CARBODY_ABOVE_SECONDARY,
)

DEFAULT_SET_3D = "CRH3"

# Where each value of each set comes from: a REFERENCES key, and how it was used.
_VERTICAL = "Goicolea2014 (the 2D set CRH3)"
SOURCES_3D: dict[str, dict[str, str]] = {
    "CRH3": {
        **{k: _VERTICAL for k in _v},
        "carbody_roll_inertia": "HuoDai2019: their roll radius of gyration on the Velaro mass",
        "carbody_yaw_inertia": "HuoDai2019: their yaw/pitch ratio on the Velaro pitch inertia",
        "bogie_roll_inertia": "HuoDai2019 (their bogie frame is 3.5 t, as the Velaro's)",
        "bogie_yaw_inertia": "HuoDai2019",
        "wheelset_roll_inertia": "HuoDai2019: their radius of gyration on the 1.8 t wheelset",
        "wheelset_spin_inertia": "HuoDai2019: their radius of gyration on the 1.8 t wheelset",
        "wheelset_yaw_inertia": "HuoDai2019: their radius of gyration on the 1.8 t wheelset",
        "primary_stiffness_x": "HuoDai2019",
        "primary_stiffness_y": "HuoDai2019",
        "primary_damping_x": "not published in either table: 0",
        "primary_damping_y": "not published in HuoDai2019: 0",
        "secondary_stiffness_x": "HuoDai2019",
        "secondary_stiffness_y": "HuoDai2019",
        "secondary_damping_x": "not published: 0",
        "secondary_damping_y": "HuoDai2019",
        "yaw_damper_damping": "MPE2019 (first stage, below blow-off; series stiffness not modelled)",
        "anti_roll_stiffness": "not published for CRH3 (it has a bar): 0, element kept",
        "primary_half_span": "MPE2019 (half of primary spring arm)",
        "secondary_half_span": "MPE2019 (half of secondary spring arm)",
        "yaw_damper_half_span": "MPE2019 (half of yaw damper arm)",
        "contact_half_span": "MPE2019 (half of track gauge, 1493 mm rolling-circle distance)",
        "primary_height": "primary forces at the axle height (MPE2019 gives no separate plane)",
        "bogie_cg_height": "MPE2019: bogie CG 0.148 m above the wheelset centre",
        "secondary_height": "MPE2019: secondary 0.162 m above the bogie CG",
        "carbody_cg_height": "MPE2019: carbody CG 0.852 m above the secondary suspension",
    },
}
_VERTICAL_CRH2 = "HuoDai2019 (the 2D set CRH2)"
_COMPARABLE = " (MPE2019's vehicle has the CRH2 geometry; comparable set, not CRH2's own)"
SOURCES_3D["CRH2"] = {
    **{k: _VERTICAL_CRH2 for k in _v2},
    **{k: "HuoDai2019" for k in ("carbody_roll_inertia", "carbody_yaw_inertia",
                                 "bogie_roll_inertia", "bogie_yaw_inertia",
                                 "wheelset_roll_inertia", "wheelset_spin_inertia",
                                 "wheelset_yaw_inertia", "primary_stiffness_x",
                                 "primary_stiffness_y", "secondary_stiffness_x",
                                 "secondary_stiffness_y", "secondary_damping_y")},
    "primary_damping_x": "not published in either table: 0",
    "primary_damping_y": "not published in HuoDai2019: 0",
    "secondary_damping_x": "not published: 0",
    "anti_roll_stiffness": "not published for CRH2: 0, element kept",
    "yaw_damper_damping": "MPE2019 (first stage, below blow-off)" + _COMPARABLE,
    **{k: SOURCES_3D["CRH3"][k] + _COMPARABLE for k in
       ("primary_half_span", "secondary_half_span", "yaw_damper_half_span", "contact_half_span",
        "bogie_cg_height", "secondary_height", "carbody_cg_height")},
    "primary_height": "primary forces at the axle height (MPE2019 gives no separate plane)",
}

# The FMU-style name, unit and meaning of each field (for a facade and the documentation).
CAR_PARAMETERS_3D = (
    ("carbody.mass", "carbody_mass", "kg", "carbody mass"),
    ("carbody.roll_inertia", "carbody_roll_inertia", "kg.m2", "carbody roll moment of inertia"),
    ("carbody.pitch_inertia", "carbody_pitch_inertia", "kg.m2", "carbody pitch moment of inertia"),
    ("carbody.yaw_inertia", "carbody_yaw_inertia", "kg.m2", "carbody yaw moment of inertia"),
    ("bogie.mass", "bogie_mass", "kg", "mass of one bogie frame"),
    ("bogie.roll_inertia", "bogie_roll_inertia", "kg.m2", "bogie frame roll moment of inertia"),
    ("bogie.pitch_inertia", "bogie_pitch_inertia", "kg.m2", "bogie frame pitch moment of inertia"),
    ("bogie.yaw_inertia", "bogie_yaw_inertia", "kg.m2", "bogie frame yaw moment of inertia"),
    ("wheelset.mass", "wheelset_mass", "kg", "mass of one wheelset"),
    ("wheelset.roll_inertia", "wheelset_roll_inertia", "kg.m2", "wheelset roll moment of inertia"),
    ("wheelset.spin_inertia", "wheelset_spin_inertia", "kg.m2", "wheelset moment of inertia about the axle"),
    ("wheelset.yaw_inertia", "wheelset_yaw_inertia", "kg.m2", "wheelset yaw moment of inertia"),
    ("primary.stiffness_x", "primary_stiffness_x", "N/m", "primary longitudinal stiffness per axle box"),
    ("primary.stiffness_y", "primary_stiffness_y", "N/m", "primary lateral stiffness per axle box"),
    ("primary.stiffness_z", "primary_stiffness_z", "N/m", "primary vertical stiffness per axle box"),
    ("primary.damping_x", "primary_damping_x", "N.s/m", "primary longitudinal damping per axle box"),
    ("primary.damping_y", "primary_damping_y", "N.s/m", "primary lateral damping per axle box"),
    ("primary.damping_z", "primary_damping_z", "N.s/m", "primary vertical damping per axle box"),
    ("secondary.stiffness_x", "secondary_stiffness_x", "N/m", "secondary longitudinal stiffness per bogie side"),
    ("secondary.stiffness_y", "secondary_stiffness_y", "N/m", "secondary lateral stiffness per bogie side"),
    ("secondary.stiffness_z", "secondary_stiffness_z", "N/m", "secondary vertical stiffness per bogie side"),
    ("secondary.damping_x", "secondary_damping_x", "N.s/m", "secondary longitudinal damping per bogie side"),
    ("secondary.damping_y", "secondary_damping_y", "N.s/m", "secondary lateral damping per bogie side"),
    ("secondary.damping_z", "secondary_damping_z", "N.s/m", "secondary vertical damping per bogie side"),
    ("yaw_damper.damping", "yaw_damper_damping", "N.s/m", "damping of one yaw damper (one per bogie side)"),
    ("anti_roll_bar.stiffness", "anti_roll_stiffness", "N.m/rad", "roll stiffness of one anti-roll bar per bogie"),
    ("bogie_half_spacing", "bogie_half_spacing", "m", "half distance between the bogie pivots l_c"),
    ("axle_half_spacing", "axle_half_spacing", "m", "half bogie wheelbase l_t"),
    ("primary.half_span", "primary_half_span", "m", "lateral half span of the axle-box springs d_w"),
    ("secondary.half_span", "secondary_half_span", "m", "lateral half span of the air springs d_s"),
    ("yaw_damper.half_span", "yaw_damper_half_span", "m", "lateral half span of the yaw dampers d_y"),
    ("contact_half_span", "contact_half_span", "m", "half the lateral distance of the nominal contact points e_0"),
    ("carbody.cg_height", "carbody_cg_height", "m", "carbody centre of gravity above the rail top"),
    ("bogie.cg_height", "bogie_cg_height", "m", "bogie frame centre of gravity above the rail top"),
    ("secondary.height", "secondary_height", "m", "secondary suspension plane above the rail top"),
    ("primary.height", "primary_height", "m", "primary suspension plane above the rail top"),
    # "wheelset.radius", not "wheel_radius": contract v2 makes wheel_radius the FMU's calculated
    # parameter (the effective r0 after the parameter set and this override)
    ("wheelset.radius", "wheel_radius", "m", "nominal rolling radius r0 (axle height above the rail top)"),
)
