# The 16 fixed-base models: name -> URDF and YAML side file (relative to this file).
# A robot.prr_dyn.yaml is a prr-dyn completion of the verbatim robot.yaml (README.md).

5bar_linkage: {urdf: 5bar_linkage/robot.urdf, yaml: 5bar_linkage/robot.yaml, verbatim_yaml: 5bar_linkage/robot.yaml}
5bar_linkage_iso3d: {urdf: 5bar_linkage_iso3d/robot.urdf, yaml: 5bar_linkage_iso3d/robot.yaml, verbatim_yaml: 5bar_linkage_iso3d/robot.yaml}
5bar_linkage_iso6d: {urdf: 5bar_linkage_iso6d/robot.urdf, yaml: 5bar_linkage_iso6d/robot.yaml, verbatim_yaml: 5bar_linkage_iso6d/robot.yaml}
battobot_6d: {urdf: battobot_6d/robot.urdf, yaml: battobot_6d/robot.yaml, verbatim_yaml: battobot_6d/robot.yaml}
cassie_like: {urdf: cassie_like/robot.urdf, yaml: cassie_like/robot.yaml, verbatim_yaml: cassie_like/robot.yaml}
digit_like: {urdf: digit_like/robot.urdf, yaml: digit_like/robot.yaml, verbatim_yaml: digit_like/robot.yaml}
digit_like_2legs: {urdf: digit_like_2legs/robot.urdf, yaml: digit_like_2legs/robot.yaml, verbatim_yaml: digit_like_2legs/robot.yaml}
digit_like_2legs_6D: {urdf: digit_like_2legs_6D/robot.urdf, yaml: digit_like_2legs_6D/robot.yaml, verbatim_yaml: digit_like_2legs_6D/robot.yaml}
disney_like: {urdf: disney_like/robot.urdf, yaml: disney_like/robot.prr_dyn.yaml, verbatim_yaml: disney_like/robot.yaml}
disney_robot: {urdf: disney_robot/robot.urdf, yaml: disney_robot/robot.prr_dyn.yaml, verbatim_yaml: disney_robot/robot.yaml}
kangaroo_like: {urdf: kangaroo_like/robot.urdf, yaml: kangaroo_like/robot.prr_dyn.yaml, verbatim_yaml: kangaroo_like/robot.yaml}
kangaroo_like_2legs: {urdf: kangaroo_like_2legs/robot.urdf, yaml: kangaroo_like_2legs/robot.prr_dyn.yaml, verbatim_yaml: kangaroo_like_2legs/robot.yaml}
robot_delta: {urdf: robot_delta/robot.urdf, yaml: robot_delta/robot.yaml, verbatim_yaml: robot_delta/robot.yaml}
talos_like: {urdf: talos_like/robot.urdf, yaml: talos_like/robot.yaml, verbatim_yaml: talos_like/robot.yaml}
true_talos_2_legs: {urdf: true_talos_2_legs/robot.urdf, yaml: true_talos_2_legs/robot.prr_dyn.yaml, verbatim_yaml: true_talos_2_legs/robot.yaml}
wl16_like: {urdf: wl16_like/robot.urdf, yaml: wl16_like/robot.yaml, verbatim_yaml: wl16_like/robot.yaml}
