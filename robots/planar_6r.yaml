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
