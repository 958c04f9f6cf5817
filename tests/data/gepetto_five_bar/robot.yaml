# Gepetto's keys only (their loader's): no task frame, no home; the tests give the task.
closed_loop: [['cut1', 'cut2']]
type: ['6D']
name_mot: ['mot1', 'mot2']
