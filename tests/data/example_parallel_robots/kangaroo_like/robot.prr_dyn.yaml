# prr-dyn completion of robot.yaml (see ../README.md). robot.yaml is the
# collection's generateYAML output verbatim: every loop 6d (its default),
# loop 1 dropped (its frame search for "closedloop1" also matches
# closedloop10_* and closedloop11_*, six names, so the pair is skipped), no
# joint_type. Here, as the two-leg model kangaroo_like_2legs publishes the
# same leg loop for loop: loops 0, 1, 2 and 6-11 are 3d (ball ends of rods
# and pistons), 3, 4, 5 stay 6d (pistons), loop 1 is restored, and the
# revolute 'sherical_4bar' (the 4-bar's ball, 'spherical_4rod' there) is
# SPHERICAL.
closed_loop: [['closedloop0_B', 'closedloop0_A'], ['closedloop1_A', 'closedloop1_B'], ['closedloop2_A', 'closedloop2_B'], ['closedloop3_B', 'closedloop3_A'], ['closedloop4_B', 'closedloop4_A'], ['closedloop5_A', 'closedloop5_B'], ['closedloop6_A', 'closedloop6_B'], ['closedloop7_B', 'closedloop7_A'], ['closedloop8_B', 'closedloop8_A'], ['closedloop9_A', 'closedloop9_B'], ['closedloop10_A', 'closedloop10_B'], ['closedloop11_B', 'closedloop11_A']]
type: ['3d', '3d', '3d', '6d', '6d', '6d', '3d', '3d', '3d', '3d', '3d', '3d']
name_mot: [ 'motor_hipz',  'motor_hip_xy1', 'motor_hip_xy2', 'motor_ankle2', 'motor_ankle1', 'motor_knee']
joint_name: ['sherical_4bar']
joint_type: ['SPHERICAL']
