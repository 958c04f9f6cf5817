# Loop closures and actuators of five_bar.urdf, Gepetto example-parallel-robots keys:
closed_loop: [['closedloop_A', 'closedloop_B']]   # frame pairs that coincide
type: ['3d']                                      # per pair: '3d' (points) or '6d'
name_mot: ['mot1', 'mot2']                        # actuated joints
# redres extras (optional; other readers ignore unknown keys), see README.md:
task_frame: effector          # frame whose pose is the task
task_coordinates: [x, y]      # task coordinates of task_frame, world axes [m]
# a guess near an assembly (effector at (0, 0.25) m, elbows outward) [rad]
home: {mot1: 2.274135, elbow1: -1.529118, mot2: 0.867457, elbow2: 1.529118}
