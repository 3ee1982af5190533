# The table scenario of panda.yaml at the acceleration level (issue 19): a 3-D
# position task on the Panda's TCP, a table below the arm (z lower bound on
# elbow and wrist) and a workspace box in x and y; every row also has an
# acceleration box, and the controller commands joint accelerations.
# Units: m, rad, s. Joint position and velocity limits come from the URDF.
robot:
  example_robot_data: panda
  locked_joints: [panda_finger_joint1]      # the fingers (the mimic finger follows), at the SRDF posture

sampling_time: 0.001                        # T, s
control_level: acceleration                 # J ddq = s (xddot_c - Jdot dq), boxes on every row's acceleration

task:
  frame: panda_hand_tcp
  components: [x, y, z]

joint_limits:
  margin: 0.01                              # rad, kept from every URDF position limit
  all:
    acceleration: 10.0                      # rad/s^2, the box [-10, 10] of every joint

control_points:
  - name: elbow
    frame: panda_link4
    components: [x, y, z]
    position: {min: [-0.6, -0.6, 0.25], max: [0.8, 0.6, 1.2]}   # m; z >= 0.25: the table
    velocity: {min: -1.0, max: 1.0}                             # m/s
    acceleration: 5.0                                           # m/s^2: what the joints' 10 rad/s^2 can
                                                                # give the wrist with other rows saturated
    margin: 0.002                                               # m
  - name: wrist
    parent: panda_link7                                         # a new frame on the wrist flange
    offset: {xyz: [0.0, 0.0, 0.107], rpy: [0.0, 0.0, 0.0]}      # m, rad: the flange
    components: [x, y, z]
    position: {min: [-0.6, -0.6, 0.25], max: [0.8, 0.6, 1.2]}
    velocity: {min: -1.0, max: 1.0}
    acceleration: 5.0
    margin: 0.002

simulation:                                 # dip the TCP towards the table and come back: without
  gain: 2500                                # K_p, 1/s^2 (K_d: critical, 100 1/s); without
                                            # the bound the wrist would go below z = 0.25 m
  path:                                     # q0: the SRDF default posture
    waypoints:
      - {relative: [0.0, 0.0, 0.0]}         # m, the TCP at q0
      - [0.6, 0.25, 0.12]                   # m, world: the low point
      - {relative: [0.0, 0.0, 0.0]}         # back to the start
    duration: 3.0                           # s, split over the segments by length
  hold: 0.5                                 # s
