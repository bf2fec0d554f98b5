# How far COMAN as built may be from its description (plant.as_built.AsBuiltTolerances):
# half-widths of uniform draws, "_rel" as fractions of the nominal value. With
# `plant.as_built: {seed: N}` in a scenario the plant runs one robot drawn within these; the
# controllers keep the nominal robot (plant/robots/coman/coman.xml, actuators.yaml).
#
# Where each number comes from. "typical" = the order stated on data sheets of that part
# class or found when real robots are weighed/identified; "chosen" = picked for the emulator
# within that order.
tolerances:
  # Links. The MJCF comes from COMAN's CAD-derived URDF (reference/coman_parameters.yaml);
  # the paper names the mismatch: "our CAD model does not match the real robot perfectly"
  # (§IV, scenario 1). CAD leaves out cables, connectors, fasteners and glue, and its
  # materials are idealised: typical mass errors of humanoid CAD models are a few percent per
  # link; CoMs shift by millimetres; inertias, derived from the same geometry and more
  # sensitive to where the unmodelled mass sits, are the least reliable.
  link_mass_rel: 0.05          # chosen: ±5 % per body
  link_com_offset_m: 0.005     # chosen: ±5 mm per CoM coordinate
  link_inertia_rel: 0.10       # chosen: ±10 % per body (one factor for its three moments)
  # Motors (Kollmorgen RBE frameless class): winding constants are specified ±10 % on data
  # sheets of this class; the paper takes k_e = k_t and so do we (one draw for both).
  torque_constant_rel: 0.10    # typical: ±10 % (k_t and k_e)
  # Winding resistance: ±10 % at 25 °C on the data sheet, and copper's +0.39 %/K makes a
  # warm motor (+25 K) another 10 % higher; the band covers the part and not the heating.
  resistance_rel: 0.10         # typical: ±10 %
  rotor_inertia_rel: 0.10      # typical: ±10 % (rotor plus the harmonic drive's wave generator)
  # Harmonic-drive friction depends on lubrication, temperature, load and the unit itself;
  # HD data sheets give no-load running torque as curves with a wide spread. The paper
  # identifies τ_co and τ_v per joint for this reason (§II.A).
  coulomb_friction_rel: 0.30   # chosen: ±30 %
  viscous_friction_rel: 0.30   # chosen: ±30 %
  # Series elastic modules: machined springs, stiffness within ±10 % of design.
  spring_stiffness_rel: 0.10   # chosen: ±10 %
  # A joint's zero is set by hand against a jig when the absolute link encoder is
  # calibrated: within two counts of the 12-bit link encoder (2 · 2π/4096 = 3.1 mrad). The
  # motor encoder is referenced to the same zero, so both read q + offset.
  encoder_zero_offset_rad: 0.003  # chosen: ±3 mrad (±0.17°)
