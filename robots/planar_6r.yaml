# The paper's setting (Kazemipour et al., Sec. III): a 6R planar arm whose tip
# tracks a planar path, with joint limits and y-limits on five control points.
# Units: m, rad, s.
robot:
  urdf: planar_6r.urdf            # relative to this file

sampling_time: 0.001              # T, s

task:
  frame: tip                      # end-effector frame
  components: [x, y]              # m = 2, world axes

joint_limits:                     # overrides the URDF for every joint
  all:
    position: {min: -1.5707963267948966, max: 1.5707963267948966}   # rad (pi/2)
    velocity: {min: -1.0, max: 1.0}                                 # rad/s

control_points:                   # at joints 2..6, y only
  - {name: cp2, frame: joint2, components: [y], position: {min: -1.1, max: 1.0}, velocity: {min: -0.8, max: 0.8}}
  - {name: cp3, frame: joint3, components: [y], position: {min: -1.1, max: 1.0}, velocity: {min: -0.8, max: 0.8}}
  - {name: cp4, frame: joint4, components: [y], position: {min: -1.1, max: 1.0}, velocity: {min: -0.8, max: 0.8}}
  - {name: cp5, frame: joint5, components: [y], position: {min: -1.1, max: 1.0}, velocity: {min: -0.8, max: 0.8}}
  - {name: cp6, frame: joint6, components: [y], position: {min: -1.1, max: 1.0}, velocity: {min: -0.8, max: 0.8}}

simulation:                       # the paper's experiment (link lengths and path are ours)
  q0: [0.5235987755982988, -0.5235987755982988, -0.5235987755982988, 1.0471975511965976, -0.5235987755982988, -0.5235987755982988]   # rad: (pi/6, -pi/6, -pi/6, pi/3, -pi/6, -pi/6)
  gain: 50                        # K_p, 1/s
  path:
    start: {relative: [0.0, 0.02]}  # m, from the tip at q0
    end: [1.0, 0.3]                 # m, world
    duration: 3.0                   # s
  hold: 0.5                       # s
