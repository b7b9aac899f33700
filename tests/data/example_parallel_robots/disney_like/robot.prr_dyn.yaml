# prr-dyn completion of robot.yaml (see ../README.md): the revolute free_universal4,
# 0.3 mm from the ankle ball centre, is fixed, as the two-leg version (disney_robot) models it.
closed_loop: [['closedloop1_B', 'closedloop1_A'], ['closedloop2_A', 'closedloop2_B'], ['closedloop3_A', 'closedloop3_B']]
type: ['6d', '6d', '6d']
name_mot: ['motor_4barlink2', 'motor_4barlink4', 'motor_hip_x', 'motor_4barlink1', 'motor_4barlink3', 'motor_ankle']
joint_name: ['free_universal4']
joint_type: ['FIXED']
