# The stack of robots/panda_stack.yaml at the acceleration level: the controller commands joint
# accelerations, every row has an acceleration box (as robots/panda_acceleration.yaml), and each
# level's feedback is K_d (xdot_d - xdot) + K_p e (K_d critical unless given). Three levels under the
# table bounds of robots/panda.yaml: 1. the TCP position along a path, 2. the TCP orientation (the gripper pointing
# down, held from q0), 3. the reference posture. The path reaches far out, where the arm
# cannot keep the gripper vertical: level 2 gives way (scaled or singular) and comes back after.
# Units: m, rad, s. Joint limits come from the URDF.
robot:
  example_robot_data: panda
  locked_joints: [panda_finger_joint1]      # the fingers (the mimic finger follows), at the SRDF posture

sampling_time: 0.001                        # T, s
control_level: acceleration                 # J_k ddq = s_k (xddot_k - Jdot_k dq), level by level

tasks:                                      # highest priority first
  - frame: panda_hand_tcp                   # 1. position, along simulation: path
    components: [x, y, z]
  - frame: panda_hand_tcp                   # 2. orientation, held at q0's (pointing down)
    components: [wx, wy, wz]
    gain: 400                               # 1/s^2 (K_d: critical, 40 1/s)
  - posture: {q: reference, gain: 25}       # 3. every joint towards the SRDF posture, 1/s^2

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
    acceleration: 5.0                                           # m/s^2
    margin: 0.002                                               # m
  - name: wrist
    parent: panda_link7                                         # a new frame on the wrist flange
    offset: {xyz: [0.0, 0.0, 0.107], rpy: [0.0, 0.0, 0.0]}      # m, rad: the flange
    components: [x, y, z]
    position: {min: [-0.6, -0.6, 0.25], max: [0.8, 0.6, 1.2]}
    velocity: {min: -1.0, max: 1.0}
    acceleration: 5.0
    margin: 0.002

simulation:
  gain: 2500                                # 1/s^2, level 1 (K_d: critical, 100 1/s)
  path:                                     # q0: the SRDF default posture
    waypoints:
      - {relative: [0.0, 0.0, 0.0]}         # m, the TCP at q0
      - [0.8, 0.0, 0.45]                    # m, world: far out, beyond the reach of a vertical gripper
      - {relative: [0.0, 0.0, 0.0]}         # back to the start
    duration: 8.0                           # s, split by length: slower than at the velocity level, where
                                            # the joints' 10 rad/s^2 let the one-task run through
  hold: 0.5                                 # s
