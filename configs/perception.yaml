# Perception preset: the defaults of shapegrasp_env.perception.config.PerceptionConfig,
# written out with their sources/derivations. Load with
#   from_yaml(PerceptionConfig, 'configs/perception.yaml')
# Unknown keys and wrong types are rejected with the key path in the message.

normals:
  # odd box side at 320x240: ~2.4 cm patch at 1 m, enough points for 2 mm noise
  window_px: 7
  # a pixel needs this share of valid neighbours in its window
  min_valid_fraction: 0.5
  # window_px is for this image width; scaled linearly otherwise
  reference_width: 320
segmentation:
  # the segment soup: one segmentation per set; neighbours join when |dz| < t_depth * max(z,
  # depth_floor)^2 (t_depth in m at 1 m range), their normals are < t_angle_deg apart and both
  # curvatures < t_curvature (paper: low angle and curvature, high depth thresholds)
  threshold_sets:
    - t_depth: 0.012
      t_angle_deg: 10.0
      t_curvature: 0.08
    - t_depth: 0.018
      t_angle_deg: 15.0
      t_curvature: 0.12
  # m; below it the depth threshold stays at t_depth * 0.49
  depth_floor: 0.7
  # per threshold set, the largest first (bounds the fitting time)
  max_segments: 40
  # a looser set's segment overlapping an earlier one this much (IoU) adds nothing
  duplicate_iou: 0.8
  # at 320x240: a 2 cm patch at 1 m is ~36 px; smaller is noise
  min_segment_px: 60
  # points per segment handed to RANSAC (uniform sample)
  max_points: 128
  # surface variation of an edge (a crease inside the normal window gives ~0.1-0.3, noise on a
  # smooth surface < 0.06 at 1 m): planar faces are grown back over such rims
  edge_curvature: 0.1
  # m; larger segments (table tops, walls) fit no descriptor
  max_extent: 0.6
ransac:
  # seeds the generator when detect() is not given one
  seed: 0
  # sphere/cylinder hypotheses (point pairs) per segment, evaluated as one batch: with >= 50 %
  # inliers the chance that no all-inlier pair is drawn is 0.75^32 = 1e-4
  iterations: 32
  # one-point plane hypotheses: 0.5^16 = 2e-5
  plane_iterations: 16
  # m; deliberately large (paper): hand adaptation absorbs it
  inlier_distance: 0.008
  # normal vs. model normal; rejects points of other surfaces
  inlier_angle_deg: 25.0
  # below this the model is not a hypothesis at all
  min_inlier_ratio: 0.4
  # visibility (segment size / expected image size) at and above which it costs nothing: a segment
  # loses its rim to the curvature test, so even a fully seen primitive is < 1
  visibility_full: 0.8
  # a segment much larger than the primitive's expected image is not explained by it: score *=
  # min(1, visibility_max / visibility)
  visibility_max: 1.5
  # Curved models must explain the points clearly better than a plane (and planes better than
  # curved models): ratio of robust costs at which the evidence factor is 0 and 1.
  evidence_ratio_none: 0.85
  evidence_ratio_full: 0.5
  # the same for cylinder vs sphere: sphere cost / cylinder cost at which the cylinder's evidence
  # is 0 and 1 (the cylinder has one parameter more, so it must win clearly)
  cylinder_sphere_ratio_none: 1.0
  cylinder_sphere_ratio_full: 1.5
  # a segment a plane explains this well (inlier share, RMS residual as a fraction of
  # inlier_distance: 2.8 mm, ~ the noise at 1 m) is flat: no sphere/cylinder is fitted
  flat_inlier_ratio: 0.95
  flat_rms_fraction: 0.35
  # the plane competes only with curved fits within the primitives' size limits
  # (docs/perception.md, "Admissible evidence"; false: every fit competes, the rule before
  # 2026-12-15)
  admissible_evidence: true
sphere:
  enabled: true
  # min: fingertips ~120 deg apart close to ~4 cm apart without meeting -> r >= 0.02 m
  min_radius: 0.02
  # max: fingers (0.07 + 0.05 m) from bases ~0.04 m off the palm centre reach past the equator of
  # a ball of r ~ 0.10 m
  max_radius: 0.1
cylinder:
  enabled: true
  # min: finger 3 and fingers 1/2 interleave when fully closed; thinner than ~1 cm slips
  min_radius: 0.01
  # max: 0.12 m fingers must wrap past the axis of the cylinder held against the palm
  max_radius: 0.08
  # min height: about one finger width (0.025 m); lower rims are disks or boxes
  min_height: 0.025
  # max height: the palm (0.076 m) grasps a section; longer than 0.5 m is a wall or a table
  max_height: 0.5
  # axis closer than this to the line of sight: seen end-on, the side surface is a thin ring that
  # fits cylinders of any axis near the ray (and no side approach exists)
  min_view_angle_deg: 20.0
box:
  enabled: true
  # closing width across the fingers: 2 * max cylinder radius ~ 0.15 m
  max_width: 0.15
  # narrower than ~1.5 cm: nothing for the fingers to close on
  min_width: 0.015
  # edge along the fingers' closing axis normal: longer than this is a table top or a wall
  max_length: 0.35
  # sharpens hull/rectangle ratio against disks
  rectangularity_exponent: 2.0
disk:
  enabled: true
  # as the spherical preshape
  min_radius: 0.02
  # max: the open spherical preshape's fingertips land 6.4-8.3 cm from the palm axis and must land
  # beyond the rim; chosen on generated objects (every disk hold had r <= 0.078 m; docs/robot.md)
  max_radius: 0.08
  # sharpens hull/circle ratio against boxes
  circularity_exponent: 2.0
pregrasp:
  # m between the primitive's surface and the palm at closing start
  standoff: 0.015
  # m: sphere pre-grasps put the palm centre this far toward fingers 1/2 (hand +x) of the
  # centre's approach ray, where the spherical preshape's closing lines meet (docs/robot.md)
  spherical_offset_x: 0.014
  # m between a disk's face and the palm: approached along the normal, the open fingertips
  # (12.4 cm from the palm, docs/robot.md) reach 5.4 cm past the face, around the rim of a lid
  # or a flat tape roll down to the support, and close on the rim from outside. At the 1.5 cm
  # standoff they met the table with the palm > 10 cm short of the pre-grasp (every disk
  # trial a collision); measured on the table env, palm 4/5.5/7/8.5/10 cm off the face:
  # 1/1/3/3/2 of 7 disk trials succeed (jar lid, flat tape roll; docs/perception.md)
  disk_standoff: 0.07
  # pre-grasps scoring less are dropped
  min_score: 0.05
  # keep at most this many per frame (best first)
  max_pregrasps: 40
refine:
  # refine_with_environment: off for the ablation
  enabled: true
  # w: environment match vs. distance from the region origin
  weight: 3.0
  # d(g_position, 0): cost per unit of region coordinate (rad; m for shifts) per rad: 90 deg costs
  # 0.63 < w when the table fills the volume
  angle_cost: 0.4
  # per m along a cylinder's axis: 4 cm cost as much as 57 deg
  shift_cost: 10.0
  # region bound around the nominal approach
  max_angle_deg: 90.0
  # closing volume in the hand frame (m): fingers sweep x in [-half_x, half_x], y in [-half_y,
  # half_y] (finger width), z in [-z_behind, z_reach] from the palm finger bases 0.025-0.05 m +
  # 0.07 m inner link
  volume_half_x: 0.1
  # palm 0.076 m wide / 2
  volume_half_y: 0.04
  volume_z_behind: 0.0
  # beyond the primitive's far side: fingertips overshoot
  volume_z_extra: 0.03
  # ... but never beyond the open fingertips' reach from the palm (docs/robot.md: 12.4 cm): a
  # 14 cm ball's volume would otherwise reach 18.5 cm and count table the fingers never touch
  # (it picked approaches from the far side of the table for 13-14 cm balls)
  volume_z_max: 0.124
  # coarse grid per angle (45 deg apart over +-90) before the local search
  grid_steps: 5
  # objective evaluations of the bounded Powell search
  local_evaluations: 8
  # refine only the best sphere/cylinder candidates of a frame
  max_refined: 4
  # pixel stride of the point cloud used for the volume tests
  crop_stride: 3
accessibility:
  enabled: true
  # pixel stride of the point cloud swept (at 320x240, scaled)
  stride: 4
  # m behind the palm (the arm's approach starts 10 cm back)
  sweep_length: 0.25
  # palm 0.076 m + finger knuckles
  half_x: 0.06
  # palm 0.046 m + margin
  half_y: 0.04
  # points this close in front of the palm still count
  front_margin: 0.005
  # colliding points are counted as 320x240 pixels: ~30 px is a 1.5 cm patch at 0.8 m, a real
  # obstacle; single flying pixels at silhouettes must not veto a grasp score *= exp(-colliding /
  # collision_scale)
  collision_scale: 30.0
  # reject above this many colliding pixels
  max_collisions: 150
tracking:
  min_rate_hz: 3.0
  # rate = hits in the last window_s / window_s
  window_s: 1.0
  # m between palm positions of one track
  max_position_distance: 0.03
  # between approach directions (and closing axes)
  max_angle_deg: 20.0
  # forget tracks not seen for this long
  max_age_s: 1.5
centroid:
  # compute the centroid candidate in detect()
  enabled: true
  # m; points this close to the support plane are the plane
  plane_distance: 0.01
  # a plane holding less of the points is no support
  min_support_fraction: 0.2
  # a box/disk face this parallel to the support and within plane_distance of it is the support
  # surface (e.g. a strip of table cut off by a dropout band), not an object
  coplanar_angle_deg: 15.0
  # pixel stride (at 320x240, scaled) of the clustered image
  stride: 2
  plane_iterations: 48
  min_cluster_px: 60
  # m; neighbouring pixels farther apart are different clusters
  depth_jump: 0.03
  # points for the support-plane RANSAC
  sample_points: 800
# m; readings beyond the sensor's range are dropped
max_depth: 3.5
# m
min_depth: 0.2
