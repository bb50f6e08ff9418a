"""The MuJoCo copy of the paper's laboratory prototype (Section 5.1): model, motors, inner loop,
encoders, odometry, and the plant that the zero-order-hold loop drives."""
