"""The plants a controller drives: the interface and the kinematic plant (`base`), and the MuJoCo
prototype (`prototype`)."""
