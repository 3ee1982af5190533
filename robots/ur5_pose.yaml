# Universal Robots UR5 from example-robot-data: a 6-D pose task on the tool flange
# (position and orientation, world axes) along a path that also turns the tool, with
# the elbow kept above a table (z >= 0.47 m) that the path's low point pushes it into.
# Units: m, rad, s. Joint limits: the URDF's.
robot:
  example_robot_data: ur5

sampling_time: 0.001                        # T, s

task:
  frame: tool0
  components: [x, y, z, wx, wy, wz]         # orientation error: log3(R_d R^T), world axes, rad

joint_limits:
  margin: 0.01                              # rad, kept from every URDF position limit
  all:
    velocity: 1.5                           # rad/s, below the URDF's 3.15
    acceleration: 10.0                      # rad/s^2, braking term near position limits

control_points:
  - name: elbow
    frame: forearm_link                     # the elbow
    components: [z]
    position: {min: 0.47}                   # m: the table (the path's low point needs 0.445)
    velocity: 1.0                           # m/s
    margin: 0.002                           # m

simulation:
  q0: [0.0, -1.5708, 1.5708, -1.5708, -1.5708, 0.0]   # rad: elbow up, tool pointing down
  gain: 20                                  # K_p, 1/s, every component
  path:
    waypoints:
      - {relative: [0.0, 0.0, 0.0]}         # m, the tool at q0
      - [0.65, 0.10, 0.15]                  # m, world: far and low (the elbow meets the table)
      - [0.45, -0.15, 0.45]
    orientations:                           # one per waypoint: start, {rpy: [r, p, y]} rad, or {quaternion: [x, y, z, w]}
      - start
      - {rpy: [3.1416, 0.35, -0.7854]}      # tool down, tilted 20 deg, turned 45 deg about z
      - {quaternion: [0.7071068, -0.7071068, 0.0, 0.0]}  # tool down, turned by -90 deg about z from q0's
    duration: 3.0                           # s, split over the segments by length
  hold: 1.0                                 # s
