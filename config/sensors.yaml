# Sensors of flexgust_sim and `flexgust simulate --sensors` (flexgust_ros/simulation/sensors.py,
# docs/ros-interface.md#sensors).  Every key is optional; these are the defaults.  Unknown keys are
# refused.  Noise per channel: a white-noise density sigma_w [unit/sqrt(Hz)] (sample standard
# deviation sigma_w * sqrt(sample_rate_hz)) and a bias random walk density [unit/sqrt(s)].
sensors:
  noise: true                 # false: the exact values (still sampled and delayed)
  latency_buffer_steps: 100   # every latency_steps must be <= this
  imu:                        # imu/<station>: sensor_msgs/Imu at each pod centre and wing tip
    stations: []              # [] = all: left_pod, center_pod, right_pod, left_tip, right_tip
    sample_rate_hz: 100.0     # a divisor of the step rate 1/dt_s
    latency_steps: 0
    # ADIS16448 values of the rotors_simulator Gazebo IMU plugin
    accel_noise_density_m_per_s2_per_sqrt_hz: 0.004
    accel_bias_random_walk_m_per_s3_per_sqrt_hz: 0.006
    gyro_noise_density_rad_per_s_per_sqrt_hz: 3.3937e-4
    gyro_bias_random_walk_rad_per_s2_per_sqrt_hz: 3.8785e-5
  strain:                     # wing/strain: std_msgs/Float64MultiArray, one moment per bridge
    # M1 torsion, M2/M3 bending at a node side: midspan, and bending at +-56 ft (nodes 9 and 23)
    stations: [M2@16r, M1@16r, M2@9l, M2@23r]
    sample_rate_hz: 100.0
    latency_steps: 0
    moment_noise_density_n_m_per_sqrt_hz: 0.5
    moment_bias_random_walk_n_m_per_sqrt_s: 0.05
