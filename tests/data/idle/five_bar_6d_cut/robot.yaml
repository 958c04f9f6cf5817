# Gepetto example-parallel-robots keys: one 6D cut between the two tip bodies
closed_loop: [['closedloop_A', 'closedloop_B']]
type: ['6d']
name_mot: ['mot1', 'mot2']
task_frame: effector
task_coordinates: [x, y]
home: {mot1: 2.274135, elbow1: -1.529118, mot2: 0.867457, elbow2: 1.529118, tip1: 0.0, tip2: -1.651558}
