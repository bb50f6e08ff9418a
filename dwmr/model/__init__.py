"""The maths, without MuJoCo, Rerun or matplotlib: the kinematic models, the gains, the references
and paths, the odometry calibration's fit, and the robot's geometry as the MJCF writes it."""
