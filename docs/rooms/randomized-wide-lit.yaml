# Written by scripts/make_room_wide_lit.py: randomized-wide, lighting near realistic's.
name: randomized-wide-lit
colors:
  link1:
    low:
    - 0.0
    - 0.13599999999999995
    - 0.6399999999999999
    high:
    - 0.36
    - 0.5840000000000001
    - 1.0
  link2:
    low:
    - 0.0
    - 0.43
    - 0.09
    high:
    - 0.36
    - 0.9199999999999999
    - 0.5099999999999999
  link3:
    low:
    - 0.7599999999999999
    - 0.53
    - 0.0
    high:
    - 1.0
    - 1.0
    - 0.36
  joints:
    low:
    - 0.0
    - 0.0
    - 0.0
    high:
    - 0.36
    - 0.36
    - 0.384
  base:
    low:
    - 0.0
    - 0.0
    - 0.0
    high:
    - 0.42
    - 0.42
    - 0.438
  target:
    low:
    - 0.7
    - 0.0
    - 0.0
    high:
    - 1.0
    - 0.36
    - 0.3
table_texture:
  kinds:
  - solid
  - checker
  - gradient
  - noise
  - stripes
  - wood
  color1:
    low:
    - 0.17999999999999997
    - 0.18999999999999997
    - 0.18999999999999997
    high:
    - 1.0
    - 0.96
    - 0.96
  color2:
    low:
    - 0.18399999999999997
    - 0.18999999999999997
    - 0.18999999999999997
    high:
    - 0.996
    - 0.96
    - 0.96
  scale:
    low: 0.01
    high: 0.47400000000000003
background_texture:
  kinds:
  - solid
  - checker
  - gradient
  - stripes
  - noise
  color1:
    low:
    - 0.0
    - 0.0
    - 0.0
    high:
    - 0.734
    - 0.71
    - 0.65
  color2:
    low:
    - 0.0
    - 0.0
    - 0.0
    high:
    - 0.65
    - 0.626
    - 0.59
  scale:
    low: 0.01
    high: 0.53
arm_material:
  specular:
    low: 0.0
    high: 0.84
  shininess:
    low: 0.0
    high: 0.9600000000000001
  reflectance: 0.0
table_material:
  specular:
    low: 0.0
    high: 0.48000000000000004
  shininess:
    low: 0.0
    high: 0.48000000000000004
  reflectance:
    low: 0.0
    high: 0.096
background_material:
  specular:
    low: 0.0
    high: 0.24000000000000002
  shininess:
    low: 0.0
    high: 0.36
  reflectance:
    low: 0.0
    high: 0.060000000000000005
lighting:
  count:
  - 2
  - 3
  pos_offset:
    low:
    - 0.527
    - 0.369
    - 0.369
    high:
    - 1.06
    - 0.82
    - 0.82
  dir_offset:
    low:
    - 0.195
    - 0.1555
    - 0.1555
    high:
    - 0.4
    - 0.34
    - 0.34
  diffuse:
    low:
    - 0.745
    - 0.7055
    - 0.616
    high:
    - 0.95
    - 0.89
    - 0.784
  ambient:
    low:
    - 0.1394
    - 0.1312
    - 0.1271
    high:
    - 0.2006
    - 0.1888
    - 0.1829
  specular:
    low:
    - 0.258
    - 0.258
    - 0.258
    high:
    - 0.34
    - 0.34
    - 0.34
  headlight_ambient:
    low: 0.054
    high: 0.1893
  headlight_diffuse:
    low: 0.154
    high: 0.2893
  shadows: true
  shadow_chance: 0.5
camera:
  pos_offset:
    low:
    - -0.036000000000000004
    - -0.064
    - -0.08000000000000002
    high:
    - 0.076
    - 0.034
    - 0.13
  rot_offset:
    low:
    - -1.7000000000000002
    - -2.6
    - -1.5
    high:
    - 3.2
    - 1.6
    - 2.0
  fovy:
    low: 46.2
    high: 51.8
distractors:
  count:
  - 0
  - 4
  shapes:
  - box
  - sphere
  - cylinder
  size:
    low: 0.018
    high: 0.102
  color:
    low:
    - 0.0
    - 0.0
    - 0.0
    high:
    - 1.0
    - 1.0
    - 1.0
  clearance: 0.15
effects:
  brightness:
    low: -0.07200000000000001
    high: 0.082
  contrast:
    low: 0.856
    high: 1.1640000000000001
  gamma:
    low: 0.856
    high: 1.1640000000000001
  hue_shift:
    low: -7.4
    high: 9.4
  saturation:
    low: 0.8400000000000001
    high: 1.26
  vignetting:
    low: 0.0
    high: 0.36
  blur:
    low: 0.0
    high: 0.84
  gaussian_noise:
    low: 0.0
    high: 4.8
  shot_noise:
    low: 0.0
    high: 0.36
  jpeg_quality:
    low: 40.0
    high: 100.0
