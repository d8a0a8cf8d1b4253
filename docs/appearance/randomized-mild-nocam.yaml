name: randomized-mild-nocam
colors:
  link1:
    low:
    - 0.05
    - 0.3
    - 0.7999999999999999
    high:
    - 0.15000000000000002
    - 0.39999999999999997
    - 0.9
  link2:
    low:
    - 0.05
    - 0.6
    - 0.25
    high:
    - 0.15000000000000002
    - 0.7000000000000001
    - 0.35
  link3:
    low:
    - 0.8999999999999999
    - 0.7
    - 0.05
    high:
    - 1.0
    - 0.8
    - 0.15000000000000002
  joints:
    low:
    - 0.06999999999999999
    - 0.06999999999999999
    - 0.06999999999999999
    high:
    - 0.16999999999999998
    - 0.16999999999999998
    - 0.16999999999999998
  base:
    low:
    - 0.09999999999999999
    - 0.09999999999999999
    - 0.13
    high:
    - 0.2
    - 0.2
    - 0.22999999999999998
  target:
    low:
    - 0.85
    - 0.06999999999999999
    - 0.05
    high:
    - 0.9500000000000001
    - 0.16999999999999998
    - 0.15000000000000002
table_texture:
  kinds:
  - solid
  - checker
  - gradient
  - noise
  - stripes
  color1:
    low:
    - 0.47
    - 0.47
    - 0.45
    high:
    - 0.77
    - 0.77
    - 0.75
  color2:
    low:
    - 0.35
    - 0.35
    - 0.33
    high:
    - 0.65
    - 0.65
    - 0.63
  scale:
    low: 0.05
    high: 0.4
background_texture:
  kinds:
  - solid
  - checker
  - gradient
  - stripes
  color1:
    low:
    - 0.15
    - 0.17
    - 0.19999999999999998
    high:
    - 0.35
    - 0.37
    - 0.4
  color2:
    low:
    - 0.1
    - 0.12
    - 0.15
    high:
    - 0.30000000000000004
    - 0.32
    - 0.35
  scale:
    low: 0.05
    high: 0.4
arm_material:
  specular:
    low: 0.0
    high: 0.5
  shininess:
    low: 0.0
    high: 0.5
  reflectance: 0.0
table_material:
  specular:
    low: 0.0
    high: 0.3
  shininess:
    low: 0.0
    high: 0.3
  reflectance: 0.0
background_material:
  specular: 0.0
  shininess: 0.0
  reflectance: 0.0
lighting:
  count:
  - 1
  - 2
  pos_offset:
    low:
    - -0.5
    - -0.5
    - -0.5
    high:
    - 0.5
    - 0.5
    - 0.5
  dir_offset:
    low:
    - -0.2
    - -0.2
    - -0.2
    high:
    - 0.2
    - 0.2
    - 0.2
  diffuse:
    low:
    - 0.35
    - 0.35
    - 0.35
    high:
    - 0.75
    - 0.75
    - 0.75
  ambient:
    low:
    - 0.0
    - 0.0
    - 0.0
    high:
    - 0.15
    - 0.15
    - 0.15
  specular:
  - 0.1
  - 0.1
  - 0.1
  headlight_ambient:
    low: 0.2
    high: 0.45
  headlight_diffuse:
    low: 0.3
    high: 0.55
  shadows: false
camera:
  pos_offset:
  - 0.0
  - 0.0
  - 0.0
  rot_offset:
  - 0.0
  - 0.0
  - 0.0
  fovy: 50.0
distractors:
  count:
  - 0
  - 0
  shapes:
  - box
  - sphere
  - cylinder
  size: 0.05
  color:
  - 0.5
  - 0.5
  - 0.5
  clearance: 0.15
effects:
  brightness:
    low: -0.05
    high: 0.05
  contrast:
    low: 0.9
    high: 1.1
  gamma:
    low: 0.9
    high: 1.1
  hue_shift:
    low: -5.0
    high: 5.0
  saturation:
    low: 0.9
    high: 1.1
  vignetting:
    low: 0.0
    high: 0.2
  blur:
    low: 0.0
    high: 0.5
  gaussian_noise:
    low: 0.0
    high: 3.0
  shot_noise: 0.0
  jpeg_quality: 0.0
