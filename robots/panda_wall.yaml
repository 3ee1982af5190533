# Franka Panda from example-robot-data with a tilted wall in front of it: the plane
# n . p = 0.70 m with n = (1, 0, 1)/sqrt(2) (world frame), leaning over the arm at 45 deg.
# The wrist and the elbow must stay on the robot's side (n . p <= 0.70 m); the TCP path
# asks to reach through the wall and come back. Units: m, rad, s.
robot:
  example_robot_data: panda
  locked_joints: [panda_finger_joint1]      # the fingers (the mimic finger follows), at the SRDF posture

sampling_time: 0.001                        # T, s

tasks:                                      # one level (a stack of tasks is a later issue)
  - frame: panda_hand_tcp
    components: [x, y, z]

joint_limits:
  margin: 0.01                              # rad, kept from every URDF position limit
  all:
    acceleration: 10.0                      # rad/s^2, braking term near position limits

control_points:
  - name: wrist
    parent: panda_link7                     # a new frame on the wrist flange
    offset: {xyz: [0.0, 0.0, 0.107]}        # m
    half_spaces:
      - {name: wall, normal: [1.0, 0.0, 1.0], max: 0.70}   # n . p <= 0.70 m (n is normalised)
    velocity: 1.0                           # m/s, |n . dp/dt|
    margin: 0.002                           # m
  - name: elbow
    frame: panda_link4
    half_spaces:
      - {name: wall, normal: [1.0, 0.0, 1.0], max: 0.70}
    velocity: 1.0
    margin: 0.002

simulation:                                 # q0: the SRDF default posture
  gain: 50                                  # 1/s
  path:
    waypoints:
      - {relative: [0.0, 0.0, 0.0]}         # m, the TCP at q0: n . p = 0.56 m
      - [0.62, 0.10, 0.45]                  # m, world: n . p = 0.76 m, beyond the wall
      - {relative: [0.0, 0.0, 0.0]}         # back to the start
    duration: 3.0                           # s, split over the segments by length
  hold: 1.0                                 # s
