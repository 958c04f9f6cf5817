# Gepetto example-parallel-robots keys (their loader's spelling): six point cuts, the rods'
# elbow joints substituted SPHERICAL
closed_loop: [['rod_1a_tip', 'platform_1a'], ['rod_1b_tip', 'platform_1b'], ['rod_2a_tip', 'platform_2a'], ['rod_2b_tip', 'platform_2b'], ['rod_3a_tip', 'platform_3a'], ['rod_3b_tip', 'platform_3b']]
type: ['3D', '3D', '3D', '3D', '3D', '3D']
name_mot: ['theta_1', 'theta_2', 'theta_3', 'zeta_1']
joint_name: [s1a, s1b, s2a, s2b, s3a, s3b]
joint_type: [SPHERICAL, SPHERICAL, SPHERICAL, SPHERICAL, SPHERICAL, SPHERICAL]
# redres's keys: the task, the redundancy (leg 1's carriage), the motors' home (elbows outside) [rad]
task_frame: platform
task_coordinates: [x, y, z]
redundant: [zeta_1]
home: {theta_1: 0.476080695485, theta_2: 0.476080695485, theta_3: 0.476080695485}
