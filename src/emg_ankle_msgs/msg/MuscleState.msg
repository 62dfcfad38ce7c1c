# State of one virtual Hill-type muscle (paper eqs. 3-11), rigid tendon.
# muscle activation a (eq. 2), dimensionless 0..1
float64 activation
# musculotendon length l_mt (eq. 4), m
float64 musculotendon_length
# contractile-element (fibre) length l_ce (eqs. 5-6), m
float64 fibre_length
# fibre velocity v_ce, m/s; + lengthening, - shortening
float64 fibre_velocity
# pennation angle phi (eq. 6), rad
float64 pennation
# force-length factor F_l (eq. 9), dimensionless
float64 force_length
# force-velocity factor F_v (eq. 10), dimensionless
float64 force_velocity
# active (contractile) force F_ce (eq. 8), N, >= 0
float64 active_force
# passive (parallel elastic) force F_pe (eq. 11), N, >= 0
float64 passive_force
# muscle force along the tendon F_m (eq. 7), N, >= 0
float64 total_force
# moment arm r (eq. 3), m
float64 moment_arm
# this muscle's signed contribution to the ankle torque (eq. 12), N*m, + dorsiflexion
float64 torque
