# The xArm7 from example-robot-data with its elbow kept above z = 0.45 m while
# the TCP path goes where only a lower elbow could take it (issue 19): the task
# becomes infeasible and the solver works at an algorithmic singularity of the
# task projected by the elbow's saturation. benchmarks/thrashing.py counts the
# joint velocity sign flips and saturation-set switches per second it causes,
# at this (velocity) level and at the acceleration level. Units: m, rad, s.
robot:
  example_robot_data: xarm7

sampling_time: 0.001                        # T, s

task:
  frame: link_eef
  components: [x, y, z]

joint_limits:                               # URDF position and velocity limits
  all:
    acceleration: 20.0                      # rad/s^2: braking here, the hard box at the acceleration level

control_points:
  - name: elbow
    frame: link4
    components: [z]
    position: {min: 0.45}                   # m: the elbow may not come lower
    velocity: 1.0                           # m/s
    acceleration: 2.0                       # m/s^2: what the joints can give the elbow

simulation:
  path:
    waypoints:
      - {relative: [0.0, 0.0, 0.0]}         # m, the TCP at the reference posture
      - [0.75, 0.0, 0.05]                   # m, world: out of reach with the elbow at 0.45 m
    duration: 1.5                           # s
  hold: 1.5                                 # s
