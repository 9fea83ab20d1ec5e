# Time-optimal durations [s] of problem_suite_1.yaml (toppra's robustness suite), the paths
# being toppra's SplineInterpolator(linspace(0, 1, n), waypoints, bc_type="clamped") under
# the problem's vlim and alim.  Where the suite records optimal_duration it is used; the
# others were computed here (the suite records none for them):
#  * small_joint_1, issue26: toppra 0.8.x itself (TOPPRA, seidel, Interpolation) on 40001
#    grid points, the spline's parameter rescaled to [0, ~duration] (the same curve; toppra
#    at fine grids on the [0, 1] parameter fails or stalls on these paths: see README.md);
#  * small_joint_2, small_joint_3: only joint 1 moves, its speed stays far below vlim, so the
#    optimum is sqrt(amplitude / alim) × tau*, tau* = 4.000539 the optimum of the unit problem
#    (waypoints 0, 1, 0, alim 1, vlim 1e3) by toppra on 40001 grid points.
small_joint_1: 0.0136312
small_joint_2: 1.26508e-4
small_joint_3: 4.00054e-5
issue26: 0.00249069
two_points_1: 0.2
two_points_2: 0.002
