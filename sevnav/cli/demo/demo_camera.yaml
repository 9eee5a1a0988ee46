# sevnav camera: image_size (h, w) [px], intrinsics [px], OpenCV distortion,
# base_from_camera: optical frame (z fwd, x right, y down) -> base (x fwd, y left, z up) [m]
image_size:
- 360
- 640
intrinsics:
  fx: 457.0073621574767
  fy: 457.0073621574767
  cx: 319.5
  cy: 179.5
distortion: []
base_from_camera:
- - 0.0
  - -0.10452846326765347
  - 0.9945218953682733
  - 0.0
- - -1.0
  - 0.0
  - 0.0
  - 0.0
- - 0.0
  - -0.9945218953682733
  - -0.10452846326765347
  - 1.3
- - 0.0
  - 0.0
  - 0.0
  - 1.0
