# The ADS-DV vehicle model (fsai.sim.vehicle). Every value here is also the default of the
# VehicleParams dataclass field of the same name; a test keeps the two equal. Units are in the
# names; keys ending _deg, _deg_s and _rpm are converted to rad, rad/s and rad/s on load.
# "ADS-DV" = the car's published facts (shared/ads-dv-can.md); "assumed" = an engineering
# estimate to replace with a measurement on the car.

# --- Chassis
mass_kg: 300.0                  # ADS-DV: about 300 kg with the AI kit, no driver
yaw_inertia_kgm2: 150.0         # assumed: Iz = k m a b with dynamic index k ~ 0.85 (mid-engined
                                # single-seater): 0.85 * 300 * 0.84 * 0.69 = 148; a uniform box
                                # of 2.815 x 1.43 m would give 249, an upper bound
cog_to_rear_axle_m: 0.69        # assumed: b, 45 % of the weight on the front axle (b / L = 0.451)
cog_height_m: 0.30              # assumed: typical FS car, battery and motor low in the chassis
wheelbase_m: 1.530              # ADS-DV
track_m: 1.200                  # ADS-DV, front and rear
roll_stiffness_front_share: 0.5 # assumed: front axle's share of the lateral load transfer

# --- Wheels and tyres (225/45 R13)
tyre_radius_m: 0.254            # ADS-DV: the official HiL model's rolling radius
wheel_inertia_kgm2: 0.4         # assumed: tyre ~7 kg at 0.22 m, rim ~5 kg, hub and disc: ~0.4
mu_peak: 1.4                    # assumed: FS slicks on dry tarmac (Magic Formula D = mu Fz);
                                # a road semi-slick gives ~1.2: measure it on the skidpad
mu_load_sensitivity: 0.1        # assumed: mu falls by 10 % per +100 % load (Pacejka pDy2 ~ -0.1);
                                # this is how lateral load transfer costs grip
tyre_nominal_load_n: 740.0      # Fz0: the mean static wheel load, m g / 4
pacejka_b_front: 11.0           # Magic Formula stiffness factor B: peak at B alpha = tan(pi/2C),
pacejka_b_rear: 13.0            # 10.8 deg front, 9.2 deg rear; B C mu = 0.38 / 0.44 per deg.
                                # Stiffer rear: mild understeer, K = 0.41 deg/g (cornering
                                # behaviour; K = m/L (b/Cf - a/Cr) with C = B C D)
pacejka_c: 1.4                  # shape factor C: Pacejka's lateral value ~1.3-1.5; the force
                                # falls to 85 % of its peak at full slide
pacejka_e: 0.0                  # curvature factor E: 0, no correction of the peak's shape
rolling_resistance: 0.015       # C_rr: racing tyres 0.01-0.02

# --- Aerodynamics (no wings; bodywork only)
air_density_kg_m3: 1.2          # ISA sea level at ~20 C
drag_area_m2: 0.8               # assumed: CdA, open-wheel car ~1.0 m^2 frontal area, Cd ~0.8
lift_area_m2: 0.3               # assumed: ClA, small downforce from the body and floor
aero_balance_front: 0.4         # assumed: front axle's share of the downforce

# --- Drivetrain: one motor, 3.5:1 belt, open differential, rear-wheel drive
motor_peak_torque_nm: 55.7      # ADS-DV: x 3.5 = 195 Nm at the axle
motor_max_speed_rpm: 4000.0     # ADS-DV: 4000 / 3.5 rpm at the wheels = 30.4 m/s road speed
motor_speed_taper_rpm: 100.0    # assumed: torque falls linearly to 0 over the last 100 rpm,
                                # so the speed limit is a smooth governor, not a bang-bang one
belt_ratio: 3.5                 # ADS-DV: motor rpm / axle rpm
axle_torque_limit_nm: 195.0     # ADS-DV: the VCU's axle torque limit (TRQ_MAX)
power_limit_w: 5000.0           # ADS-DV: 5 kW electrical power limit
drivetrain_efficiency: 0.85     # assumed: axle mechanical / electrical power (motor, inverter,
                                # belt); P_elec = T_axle omega_axle / eta

# --- Brakes: hydraulic, requested as 0-100 % of pressure; torque at 100 % per axle
brake_torque_front_nm: 700.0    # assumed: sized so 100 % brings the front axle to its lock
brake_torque_rear_nm: 300.0     # threshold at ~1.2 g (balance 70 % front, the dynamic load
                                # share at that deceleration): the front locks first (stable)

# --- Steering (front wheel angle)
steering_limit_deg: 21.0        # ADS-DV 2021 spec (the 2026 DBC allows 30): the VCU's ANGLE_MAX
steering_rate_deg_s: 60.0       # assumed: lock to lock in 0.7 s; measure ANGLE vs ANGLE_REQUEST

# --- Actuator lags (first order)
torque_time_constant_s: 0.05    # assumed: the VCU and inverter's torque ramp
brake_time_constant_s: 0.10     # assumed: hydraulic pressure build-up of the brake actuator

# --- Low speed and integration
kinematic_below_m_s: 1.0        # purely kinematic below this speed (no tyre slip, no NaN at 0)
dynamic_above_m_s: 3.0          # purely dynamic above; a linear blend in between
kinematic_time_constant_s: 0.02 # how fast the kinematic part pulls vy and yaw rate to the
                                # no-slip values (implicit, so stable at standstill)
substep_hz: 500                 # fixed integration rate (>= 500); step(dt) takes ceil(dt * hz)
