-- Camera extrinsics from the board's AprilTags (Checkpoint 2, Task 2.5).
--
--   armlab run scripts/tasks/calibrate.lua --headless [--arg images=true] [--arg colours=true]
--
-- Finds the tags, solves the camera pose (saved to calibration.json under the data directory,
-- loaded at every start), fits the depth-bias correction on the board, and reports where the
-- camera is. With images=true it also writes
-- tags.png (the detections drawn on the frame) and workspace.png (the top-down view). With
-- colours=true (a block of each colour on the board first) it fits the colour windows to the
-- room's light (colours.json, loaded at every start).
local ctx = ...
-- The arm is in the picture: out of the camera's way first.
assert(require("motion").clear_view())
local ok, message = calib.from_tags()
if not ok then error("calibration failed: " .. message, 0) end
log.info(message)
local T = assert(calib.extrinsics())
log.info(string.format("world → camera: [%.4f %.4f %.4f %.1f] [%.4f %.4f %.4f %.1f] [%.4f %.4f %.4f %.1f]",
  T[1][1], T[1][2], T[1][3], T[1][4], T[2][1], T[2][2], T[2][3], T[2][4], T[3][1], T[3][2], T[3][3], T[3][4]))
-- The depth bias across the image (the L515 reads up to ~13 mm too far), fitted on the board.
local fitted, report = calib.fit_depth()
if fitted then log.info(report) else log.warn("depth correction: " .. report) end
-- Check: the centre of the board, seen and deprojected, lands near z = 0.
local u, v = assert(cam.world_to_pixel(200, 0, 0))
local x, y, z = cam.pixel_to_world(u, v)
if x then log.info(string.format("board centre → pixel (%.1f, %.1f) → (%.1f, %.1f, %.1f) mm", u, v, x, y, z)) end
if ctx and ctx.args and ctx.args.colours == "true" then
  local fit, err = calib.colours()
  if not fit then error("colour fit failed: " .. err.message, 0) end
end
if ctx and ctx.args and ctx.args.images == "true" then
  assert(cam.save_image("tags", "tags.png"))
  assert(cam.save_image("workspace", "workspace.png"))
  log.info("wrote tags.png and workspace.png")
end
