"""The options of the built-in parts, by factory, for `dwmr run --help` to list without
importing the parts (MuJoCo, SciPy). Generated from the factories' signatures by
`python tools/part_options.py` (dwmr.runs.registry.option_table); tests/test_registry.py checks
it against them: do not edit."""
OPTIONS = {
    'dwmr.controllers.paper:exact_design':
        ('eps', 'poles_e1', 'poles_e2', 'poles_et1', 'printed_gains', 'mode'),
    'dwmr.controllers.euler:EulerController':
        ('poles', 'q_rest'),
    'dwmr.controllers.dfl:DFLController':
        ('kp', 'kd', 'xi_min', 'feedforward'),
    'dwmr.controllers.kanayama:KanayamaController':
        ('kx', 'ky', 'ktheta', 'feedforward'),
    'dwmr.controllers.robust:ExactRobust':
        ('origin', 'pole_map', 'combine', 'rho', 'delta', 'lambda_e2', 'lambda_e1', 'lambda_et1', 'z_e2', 'z_e1'),
    'dwmr.controllers.point:ExactPoint':
        ('b', 'lam'),
    'dwmr.controllers.drive_point:ExactDrive':
        ('b', 'lam', 'drive'),
    'dwmr.controllers.pure_pursuit:PurePursuit':
        ('k', 'Lfc', 'k_s', 'feedforward'),
    'dwmr.controllers.rear_wheel:RearWheelFeedback':
        ('k_th', 'k_e', 'k_s', 'feedforward'),
    'dwmr.controllers.lqr:LQRSteering':
        ('q_e', 'q_th', 'r', 'v_min', 'k_s', 'feedforward'),
    'dwmr.controllers.mpc:LinearMPC':
        ('horizon', 'q_pos', 'q_th', 'r_v', 'r_w', 'wheel_speed_max'),
    'dwmr.plants.prototype.plant:MujocoPlant.from_options':
        ('model', 'inner_loop', 'faults'),
    'dwmr.plants.base:KinematicPlant':
        ('model',),
    'dwmr.model.references:paper_path':
        ('line1', 'radius', 'line2'),
    'dwmr.model.references:circle':
        ('radius', 'duration'),
    'dwmr.model.references:figure8':
        ('a', 'b', 'duration'),
    'dwmr.model.paths.tracks:sine':
        ('amplitude', 'wavelength', 'periods', 'v_max', 'a_max', 'd_max', 'omega_max', 'wheel_max', 'j_max',
         'duration'),
    'dwmr.model.paths.tracks:umbmark_ccw':
        ('side', 'corner_radius', 'v_max', 'a_max', 'd_max', 'omega_max', 'wheel_max', 'j_max', 'duration', 'laps'),
    'dwmr.model.paths.tracks:umbmark_cw':
        ('side', 'corner_radius', 'v_max', 'a_max', 'd_max', 'omega_max', 'wheel_max', 'j_max', 'duration', 'laps'),
    'dwmr.model.paths.tracks:lane_change':
        ('lead', 'length', 'width', 'v_max', 'a_max', 'd_max', 'omega_max', 'wheel_max', 'j_max', 'duration'),
    'dwmr.model.paths.tracks:line':
        ('length', 'v_max', 'a_max', 'd_max', 'omega_max', 'wheel_max', 'j_max', 'duration'),
    'dwmr.model.paths.tracks:s_curve':
        ('radius', 'angle_deg', 'lead', 'v_max', 'a_max', 'd_max', 'omega_max', 'wheel_max', 'j_max', 'duration'),
}
