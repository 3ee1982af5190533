# Franka Panda from example-robot-data, three prioritised task levels under the table bounds of
# robots/panda.yaml: 1. the TCP position along a path, 2. the TCP orientation (the gripper pointing
# down, held from q0), 3. the reference posture. The path reaches far out, where the arm
# cannot keep the gripper vertical: level 2 gives way (scaled or singular) and comes back after.
# Units: m, rad, s. Joint limits come from the URDF.
robot:
  example_robot_data: panda
  locked_joints: [panda_finger_joint1]      # the fingers (the mimic finger follows), at the SRDF posture

sampling_time: 0.001                        # T, s

tasks:                                      # highest priority first
  - frame: panda_hand_tcp                   # 1. position, along simulation: path
    components: [x, y, z]
  - frame: panda_hand_tcp                   # 2. orientation, held at q0's (pointing down)
    components: [wx, wy, wz]
    gain: 20                                # 1/s
  - posture: {q: reference, gain: 5}        # 3. every joint towards the SRDF posture, 1/s

joint_limits:
  margin: 0.01                              # rad, kept from every URDF position limit
  all:
    acceleration: 10.0                      # rad/s^2, braking term near position limits

control_points:
  - name: elbow
    frame: panda_link4
    components: [x, y, z]
    position: {min: [-0.6, -0.6, 0.25], max: [0.8, 0.6, 1.2]}   # m; z >= 0.25: the table
    velocity: {min: -1.0, max: 1.0}                             # m/s
    margin: 0.002                                               # m
  - name: wrist
    parent: panda_link7                                         # a new frame on the wrist flange
    offset: {xyz: [0.0, 0.0, 0.107], rpy: [0.0, 0.0, 0.0]}      # m, rad: the flange
    components: [x, y, z]
    position: {min: [-0.6, -0.6, 0.25], max: [0.8, 0.6, 1.2]}
    velocity: {min: -1.0, max: 1.0}
    margin: 0.002

simulation:
  gain: 50                                  # 1/s, level 1
  path:                                     # q0: the SRDF default posture
    waypoints:
      - {relative: [0.0, 0.0, 0.0]}         # m, the TCP at q0
      - [0.8, 0.0, 0.45]                    # m, world: far out, beyond the reach of a vertical gripper
      - {relative: [0.0, 0.0, 0.0]}         # back to the start
    duration: 3.0                           # s, split over the segments by length
  hold: 0.5                                 # s
