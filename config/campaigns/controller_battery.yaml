# Controller scenario battery (docs/campaigns.md#controller-battery): the example gust-load-
# alleviation controller flies every scenario in ROS 2 lockstep against the simulator node, open
# loop (no controller; the battery answers each state with trim) and closed loop on the same seed.
#   flexgust campaign config/campaigns/controller_battery.yaml --workers 1
# One case per scenario; each starts its own simulator node (20-40 s of trim, modes and kernels on
# a busy 2-core host) and flies both loops at about 150-250 lockstep steps per second.
units: us_customary
name: GLA controller battery
analyses:
  controller_battery:
    controller: ["{python}", -m, flexgust_ros.ros.gla_controller, --ros-args,
                 --params-file, "{config}/gla_controller.yaml"]
    outputs: [midspan_bending_moment, midspan_shear, midspan_twisting_moment, M2@8r]
    dt_s: 0.01
    lockstep_timeout_s: 1.0
    case_timeout_s: 900
    scenarios:
      - {name: 1-cos H 50 ft up, gust_model: one_minus_cosine, amplitude_ft_per_s: 4.0, gradient_ft: 50, duration_s: 20}
      - {name: 1-cos H 150 ft up, gust_model: one_minus_cosine, amplitude_ft_per_s: 4.0, gradient_ft: 150, duration_s: 25}
      - {name: 1-cos H 350 ft up, gust_model: one_minus_cosine, amplitude_ft_per_s: 4.0, gradient_ft: 350, duration_s: 40}
      - {name: turbulence 1 ft/s L 2500 ft, gust_model: non_uniform, sigma_ft_per_s: 1.0, length_scale_ft: 2500, seed: 5, duration_s: 120}
      - {name: turbulence 3 ft/s L 2500 ft, gust_model: non_uniform, sigma_ft_per_s: 3.0, length_scale_ft: 2500, seed: 5, duration_s: 120}
      - {name: turbulence 1 ft/s L 500 ft, gust_model: non_uniform, sigma_ft_per_s: 1.0, length_scale_ft: 500, seed: 5, duration_s: 120}
      - {name: uniform turbulence 1 ft/s, gust_model: uniform, sigma_ft_per_s: 1.0, length_scale_ft: 2500, seed: 5, duration_s: 120}
      - {name: 1-cos H 150 ft at 150 lb, gust_model: one_minus_cosine, amplitude_ft_per_s: 4.0, gradient_ft: 150, duration_s: 25, center_pod_mass_lbm: 150}
      - {name: 1-cos H 150 ft at 300 lb, gust_model: one_minus_cosine, amplitude_ft_per_s: 4.0, gradient_ft: 150, duration_s: 25, center_pod_mass_lbm: 300}
outputs:
  directory: campaign_results/controller_battery
