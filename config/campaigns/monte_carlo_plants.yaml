# Monte Carlo turbulence on both plants: 8 seeds x 10 minutes of non-uniform turbulence (sigma
# 1 ft/s, L 2500 ft) through the linear and the nonlinear plant on the same gust streams; the
# level-crossing counts of each against Rice's formula (the nonlinear plant's from the paper-band
# statistics of the linearization, docs/campaigns.md#monte-carlo).
units: us_customary
name: Monte Carlo turbulence, linear and nonlinear plant
variants:
  center_pod_mass_lbm: [250]
  plant: [linear, nonlinear]
analyses:
  monte_carlo:
    gust_model: non_uniform
    sigma_ft_per_s: 1.0
    length_scale_ft: 2500
    seeds: [1, 2, 3, 4, 5, 6, 7, 8]
    duration_s: 600
    outputs: [midspan_bending_moment, midspan_shear, tip_vz]
    levels_sigma: [0, 0.5, 1, 1.5, 2, 2.5, 3]
outputs:
  directory: campaign_results/monte_carlo_plants
