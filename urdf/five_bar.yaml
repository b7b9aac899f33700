# Extended-URDF side file (Gepetto example-parallel-robots convention) for
# urdf/five_bar.urdf: the same five-bar, loop and actuation given here
# instead of by <loop> and <transmission> (which this file replaces).
closed_loop:
  - [tip_2, tip_1]
type: [3d]
name_mot: [motor_1, motor_2]
