# Parameters of flexgust_node (node name flexgust_sim).  SI units; every key is described, with its
# range, by the node's parameter descriptors (`ros2 param describe /flexgust_sim <name>`) and in
# docs/ros-interface.md#parameters.
#   flexgust_node --ros-args --params-file config/flexgust_node.yaml [-p name:=value ...]
/**:
  ros__parameters:
    aircraft_config: ""            # "" = the shipped paper aircraft, config/patil_taylor_2006.yaml
    # center_pod_kg / airspeed_mps default to the aircraft file (113.4 kg, 12.192 m/s); retrim applies changes
    # center_pod_kg: 113.398
    # airspeed_mps: 12.192
    plant: linear                  # linear | nonlinear (the full nonlinear model, 0.3-0.7 ms a step)
    dt_s: 0.01                     # [s] step = sim-time period of every state topic
    time_mode: realtime            # realtime | fast | lockstep
    real_time_factor: 1.0          # [-] realtime only
    lockstep_timeout_s: 1.0        # [s] wall time to wait for the command stamped t_k (lockstep)
    start_paused: false
    gust:
      model: non_uniform           # non_uniform | uniform | discrete | none | one_minus_cosine
      sigma_mps: 0.3048            # [m/s] 1 ft/s RMS (the paper's unit intensity); 1-cos: amplitude
      length_scale_m: 762.0        # [m] 2500 ft
      seed: 1
      gradient_m: 30.0             # [m] 1-cos gust: gradient H (half the gust length)
      start_s: 1.0                 # [s] 1-cos gust: when its front reaches the reference node
      preview_time_s: 0.0          # [s] gust/preview: the gust each strip meets this much later; 0 = off
      preview_noise_mps: 0.0       # [m/s] white noise on gust/preview; 0 = exact
    surfaces: [flap_left_outer, flap_left_mid, flap_left_inner,
               flap_right_inner, flap_right_mid, flap_right_outer]   # order of control_surfaces/commands
    command_timeout_s: 0.5         # [s] sim time; stale commands fall back to trim; 0 = never
    thrust_max_n: 200.0            # [N] per motor
    markers_rate_hz: 10.0          # [Hz] wall clock; 0 = off
    diagnostics_rate_hz: 1.0       # [Hz] wall clock; 0 = off
    rerun:
      mode: file                   # file | off | spawn | connect
      path: flexgust_sim.rrd
      url: ""
    bag:
      path: ""                     # rosbag2 (MCAP) directory to create; "" = off
      topics: [""]                 # [""] = every published and subscribed topic
    max_steps: 0                   # 0 = forever
    duration_s: 0.0                # [s] sim time; 0 = forever
