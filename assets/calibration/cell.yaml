# Cell calibration of the real palletizing cell (metres, degrees, robot base frame: z up).
# The pallet frame's origin is the pallet's minimum corner on its top surface; its x/y axes are the
# planner's grid axes. A buffer slot's origin is where the centre of an arriving box's bottom rests.
robot:
  model: ur5e                    # robosuite's MJCF folder (robosuite/models/assets/robots/ur5e)
  tool_offset: 0.08              # suction cup face, metres along the flange z axis
  home: [0.0, -1.5708, 1.5708, -1.5708, -1.5708, 0.0]
  joint_limits_deg:              # soft limits, inside the MJCF ranges
    - [-270, 270]
    - [-190, 10]
    - [-170, 170]
    - [-270, 90]
    - [-270, 90]
    - [-300, 300]
  max_joint_speed_deg_s: 180
  max_joint_acceleration_deg_s2: 900
pallet:
  origin: [0.20, -0.305, -0.40]
  yaw_deg: 0
  metres_per_cell: 0.0254        # planner grid cell (1 inch) in metres
buffer:
  slots:
    - {origin: [0.05, 0.55, -0.30], yaw_deg: 0}
  slot_radius: 0.08              # a tag further than this from every slot is refused
motion:
  approach_height: 0.12          # pre-pick / pre-place pose above the contact pose
  clearance: 0.05                # a held box passes this far above the highest box on the pallet
workspace: [[-0.85, -0.85, -0.42], [0.85, 0.85, 0.70]]
camera:
  intrinsics: {width: 640, height: 480, fx: 615.0, fy: 615.0, cx: 320.0, cy: 240.0,
               distortion: [0.0, 0.0, 0.0, 0.0, 0.0]}
  extrinsics:                    # camera pose in the base frame, OpenCV axes (z forward, y down)
    position: [0.05, 0.90, 0.35]
    quaternion: [0.300639, 0.953738, 0.0, 0.0]
tolerance:                       # achieved vs planned tool pose at every place
  position: 0.002
  yaw_deg: 0.5
can:                             # the cell's bus layout and the driver's watchdog
  joint_node_ids: [1, 2, 3, 4, 5, 6]
  gripper_node_id: 16
  bitrate: 500000
  heartbeat_timeout_s: 0.3       # drives beat every 50 ms (0x1017)
  feedback_timeout_s: 0.2        # TPDO1 comes every 10 ms
  clamp_margin_deg: 0.5          # targets this close outside a soft limit are clamped, further ones refused
  move_timeout_margin_s: 1.0     # a move may take this much longer than its profile before it is a fault
