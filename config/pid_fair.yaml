# pid: the best trial of two equal-budget Optuna studies (sim/tuning/fair.yaml, and the same with every factor over [0.3, 3]; 120 trials for each controller in each), a reference for the comparisons of docs/robustness.md, not a recommendation.
/**/controller:
  ros__parameters:
    algorithm: pid
    stages: [gyro_bias]
    scaling: vehicle
    att_p: [18.8012298, 18.8012298, 11.5699876]
    rate_p: [1.01928106, 1.01928106, 1.81205522]
    rate_i: [1.73747569, 1.73747569, 1.73747569]
    rate_d: [0.0113463659, 0.0113463659, 0.0]
