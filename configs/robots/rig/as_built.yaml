# How far the single-joint rig as built may be from its description
# (plant.as_built.AsBuiltTolerances; half-widths of uniform draws, "_rel" as fractions of
# the nominal value). The actuator's bands are COMAN's (configs/robots/coman/as_built.yaml
# says where each comes from): the rig carries one COMAN-like joint. Its link is a
# machined test mass, weighed and measured, so its bands are tighter than a robot's CAD.
tolerances:
  link_mass_rel: 0.02          # chosen: a weighed test mass, ±2 %
  link_com_offset_m: 0.002     # chosen: ±2 mm
  link_inertia_rel: 0.05       # chosen: ±5 %
  torque_constant_rel: 0.10    # typical: ±10 % (k_t and k_e), as COMAN's
  resistance_rel: 0.10         # typical: ±10 %, as COMAN's
  rotor_inertia_rel: 0.10      # typical: ±10 %, as COMAN's
  coulomb_friction_rel: 0.30   # chosen: ±30 %, as COMAN's
  viscous_friction_rel: 0.30   # chosen: ±30 %, as COMAN's
  spring_stiffness_rel: 0.10   # chosen: ±10 %, as COMAN's
  encoder_zero_offset_rad: 0.003  # chosen: ±3 mrad, as COMAN's
