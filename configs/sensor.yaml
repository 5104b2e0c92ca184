# The wrist depth sensor (Asus Xtion Pro Live as the paper used it). Every key is optional;
# the defaults live in shapegrasp_env/sim/sensor.py (SensorConfig) and sim/noise.py
# (NoiseParams), with their sources. Load: config.from_yaml(SensorConfig, "configs/sensor.yaml").
width: 320              # the paper's resolution
height: 240
fov_x_deg: 58.0         # Xtion spec
fov_y_deg: 45.0
min_range: 0.5          # m; spec 0.8, in practice readings from ~0.5 (hardware.md)
max_range: 3.5          # m
noise: true
baseline_m: 0.075       # projector - IR camera baseline
coarse_stride: 4        # ray-casting grid step (px); 1 casts every pixel
geom_groups: null       # null: every geom group that holds a collision geom
exclude_camera_body: true
noise_params:
  sigma_base_m: 0.0012      # Nguyen, Izadi & Lovell 2012: axial sigma_z terms
  sigma_quad_m: 0.0019
  sigma_quad_z0_m: 0.4
  sigma_angle_m: 0.0001
  lateral_sigma_px: 0.8     # ... lateral sigma_L at 640x480
  lateral_angle_px: 0.035
  disparity_step_px: 0.125  # 1/8 px disparity quantization at the native 640 px width
  native_width: 640
  grazing_start_deg: 70.0   # dropout probability ramps from 0 here ...
  grazing_full_deg: 85.0    # ... to 1 here
  edge_threshold_m: 0.02    # depth jump that counts as an edge (lateral noise band)
  shadow: true              # projector shadow beside depth edges
  projector_side: 1         # projector at +x (right) of the IR camera
