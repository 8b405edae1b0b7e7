---@meta armlab
-- LuaLS type stubs of the armlab scripting API. Units: mm and rad (rad/s, rad/s², mm/s).
-- Contract: expected failures return `nil, err` (IK with no solution, a missing data file, no
-- camera): `err` is an armlab.Error, a table {kind, message} that reads as its message
-- (print(err), log.warn(err), "why: " .. err, err:find(...)); misuse (wrong types, commands
-- the safety layer rejects) raises an error at your line.
-- Calls marked "waits" yield to the runtime until done: the dashboard stays live and a stop
-- always works.

---All six are needed (a missing one is an error that names it); an angle beyond ±2π is an error
---that suggests math.rad. The tool points down at roll = math.pi, pitch = 0.
---Why an expected failure happened (`err.kind`): no_camera, camera (no usable frame),
---not_calibrated (calibrate first), calibration (could not be fitted from what was seen),
---unreachable (no IK solution, or the path leaves the reach), out_of_view (outside what the
---camera sees or has depth for), file (not read or written: missing, damaged, a full disk),
---controller (the arm did not do it: stopped before the move ended, or its controller lacks it
---or did not answer), vision (detection failed),
---world (the simulated world refused it).
---@alias armlab.ErrorKind "no_camera"|"camera"|"not_calibrated"|"calibration"|"unreachable"|"out_of_view"|"file"|"controller"|"vision"|"world"

---An expected failure: the second value of a call that returned nil. It reads as its message
---wherever a string is read (tostring, .., #, string methods, string.format's %s).
---@class armlab.Error
---@field kind armlab.ErrorKind
---@field message string what happened and what to do, as a person reads it
---@field fit? table a fit that was made and is in use but could not be saved (calib.intrinsics, calib.volume)

---@class Pose
---@field x number mm
---@field y number mm
---@field z number mm
---@field roll number rad, about fixed X
---@field pitch number rad, about fixed Y
---@field yaw number rad, about fixed Z
---@field [1] number x (mm); a pose may also be written {x, y, z, roll, pitch, yaw}

---@alias Joints number[] joint angles, rad, base first

---@class MoveOptions
---@field speed? number peak joint speed, rad/s (default 0.2π)
---@field accel? number joint acceleration, rad/s² (default 10)
---@field flange? boolean pose of the flange instead of the tool point (move_to, move_line)
---@field step? number move_line step, mm (default 5)

---@class ArmState
---@field joints Joints
---@field velocities number[] rad/s
---@field moving boolean
---@field mode "position"|"teach"|"jog"|"stopped"
---@field gripper "open"|"closed"|"moving"|"stopped"
---@field fault string|nil
---@field backend string

---@class TaskContext
---@field args table<string, string> `--arg key=value` pairs (and `seed`)
---@field generation integer script version (1, then +1 per reload)
---@field robot string robot name

arm = {}

---Current joint angles (rad).
---```lua
---local q = arm.joints()
---log.info(string.format("base at %.1f°", math.deg(q[1])))
---```
---@return Joints
function arm.joints() end

---The arm's state.
---```lua
---local s = arm.state()
---if s.fault then log.warn("the arm reports: " .. s.fault) end
---```
---@return ArmState
function arm.state() end

---Pose of the tool point (or the flange) from our FK of the current joints.
---```lua
---local p = arm.pose()
---log.info(string.format("tool at (%.1f, %.1f, %.1f) mm", p.x, p.y, p.z))
---```
---@param opts? {flange?: boolean}
---@return Pose
function arm.pose(opts) end

---Move to joint angles (rad); waits until arrived. Raises if the safety layer rejects it.
---```lua
---assert(arm.move_j({0, math.rad(10), math.rad(30), 0, math.rad(20), 0}, {speed = 0.5}))
---```
---@param q Joints
---@param opts? MoveOptions
---@return true|nil ok
---@return armlab.Error|nil err (kinds: controller)
function arm.move_j(q, opts) end

---Move to a pose of the tool point via IK (nearest solution to the current joints); waits.
---Returns nil, err when no IK solution exists.
---```lua
---local ok, err = arm.move_to({x = 250, y = 0, z = 120, roll = math.pi, pitch = 0, yaw = 0})
---if not ok then log.warn("cannot go there: " .. err) end
---```
---@param pose Pose|number[]
---@param opts? MoveOptions
---@return true|nil ok
---@return armlab.Error|nil err (kinds: unreachable, controller)
function arm.move_to(pose, opts) end

---Move the tool point along a straight line in small Cartesian steps; waits. Every step is
---checked before anything moves; nil, err if a step has no IK or crosses a singularity.
---```lua
---assert(arm.move_line({x = 250, y = 0, z = 60, roll = math.pi, pitch = 0, yaw = 0}, {speed = 40}))
---```
---@param pose Pose|number[]
---@param opts? MoveOptions speed in mm/s here
---@return true|nil ok
---@return armlab.Error|nil err (kinds: unreachable, controller)
function arm.move_line(pose, opts) end

---Open, close or stop the gripper; waits for the dwell (the gripper has no feedback).
---```lua
---assert(arm.gripper("close"))
---```
---@param cmd "open"|"close"|"stop"
---@return true|nil ok
---@return armlab.Error|nil err (kinds: controller)
function arm.gripper(cmd) end

---Open the gripper; waits.
---```lua
---assert(arm.open_gripper())
---```
---@return true|nil ok
---@return armlab.Error|nil err (kinds: controller)
function arm.open_gripper() end

---Close the gripper; waits.
---```lua
---assert(arm.close_gripper())
---```
---@return true|nil ok
---@return armlab.Error|nil err (kinds: controller)
function arm.close_gripper() end

---Move to the robot's `home` pose; waits.
---```lua
---assert(arm.home())
---```
---@param opts? MoveOptions
---@return true|nil ok
---@return armlab.Error|nil err (kinds: controller)
function arm.home(opts) end

---Stop now (motion, jog, queued line steps).
---```lua
---dash.key("x", "stop the arm", function() arm.stop() end)
---```
function arm.stop() end

---Teach (free-drive) mode on or off.
---```lua
---arm.teach(true) -- move the arm by hand now
---time.sleep(5)
---arm.teach(false)
---```
---@param on boolean
function arm.teach(on) end

---In teach mode, move the joints as a hand would (the simulator's stand-in for a person).
---```lua
---arm.teach(true)
---arm.set_joints({0.3, 0.2, 0.5, 0, 0.3, 0}) -- the simulator's hand
---```
---@param q Joints
function arm.set_joints(q) end

---Joint-velocity jog (rad/s per joint); all zeros ends it.
---```lua
---arm.jog({0.1, 0, 0, 0, 0, 0}) -- the base turns at 0.1 rad/s
---time.sleep(1)
---arm.jog({0, 0, 0, 0, 0, 0})
---```
---@param velocities number[]
function arm.jog(velocities) end

---The vendor's FK of q (the real Lite 6); nil, err where there is none (the simulator).
---```lua
---local p, err = arm.vendor_fk(arm.joints())
---if p then log.info(kin.distance(p, kin.fk(arm.joints()))) else log.info(err) end
---```
---@param q Joints
---@return Pose|nil pose
---@return armlab.Error|nil err (kinds: controller)
function arm.vendor_fk(q) end

---The firmware's 28-float DH list (register 67 on the Lite 6); nil, err where there is none.
---```lua
---local dh, err = arm.firmware_dh()
---if dh then log.info(#dh .. " numbers") end
---```
---@return number[]|nil list 7 rows of [offset, d, alpha, a]
---@return armlab.Error|nil err (kinds: controller)
function arm.firmware_dh() end

---The arm's per-joint kinematic calibration (register 8) as origins {x, y, z, roll, pitch, yaw}
---(mm, rad); nil, err where there is none (the simulator).
---```lua
---local origins, err = arm.calibration()
---if origins then log.info(#origins .. " joint origins") end
---```
---@return number[][]|nil origins
---@return armlab.Error|nil err (kinds: controller)
function arm.calibration() end

kin = {}

---FK by product of exponentials (or opts.method "dh" / "mdh"), at the tool point unless
---opts.flange. With opts.compensated, where the arm really is for commanded joints q: the joints
---given way as this station's fitted sag model says (calib.volume; an error without one).
---```lua
---local p = kin.fk({0, 0, 0, 0, 0, 0})
---log.info(string.format("zero pose: x %.1f z %.1f mm", p.x, p.z))
---```
---@param q Joints
---@param opts? {method?: "dh"|"mdh"|"pox", flange?: boolean, compensated?: boolean}
---@return Pose pose
function kin.fk(q, opts) end

---The joints to command so that the arm really is at joints q (rad), by this station's fitted sag
---model (calib.volume); nil and why without one.
---```lua
---local q = assert(kin.ik({x = 300, y = 0, z = 20, roll = math.pi, pitch = 0, yaw = 0}))[1]
---local aim = kin.compensate(q) or q
---```
---@param q Joints
---@return Joints|nil commanded
---@return armlab.Error|nil err (kinds: not_calibrated, unreachable)
function kin.compensate(q) end

---This station's fitted sag model (offsets rad, compliance rad per N·m, per joint), or nil.
---```lua
---local sag = kin.sag()
---log.info(sag and "a fitted sag model" or "no sag model")
---```
---@return {offsets: number[], compliance: number[]}|nil sag
function kin.sag() end

---FK as a 4×4 homogeneous matrix (rows, mm), same options as kin.fk.
---```lua
---local T = kin.fk_matrix(arm.joints())
---log.info(string.format("tool z axis: (%.2f, %.2f, %.2f)", T[1][3], T[2][3], T[3][3]))
---```
---@param q Joints
---@param opts? {method?: "dh"|"mdh"|"pox", flange?: boolean}
---@return number[][] T
function kin.fk_matrix(q, opts) end

---FK by standard DH.
---```lua
---local a, b = kin.fk_dh(arm.joints()), kin.fk_pox(arm.joints())
---log.info(kin.distance(a, b) .. " mm apart")
---```
---@param q Joints
---@param opts? {flange?: boolean}
---@return Pose pose
function kin.fk_dh(q, opts) end

---FK by product of exponentials.
---```lua
---local p = kin.fk_pox(arm.joints(), {flange = true})
---```
---@param q Joints
---@param opts? {flange?: boolean}
---@return Pose pose
function kin.fk_pox(q, opts) end

---Every IK solution within the joint limits, nearest the seed first (default seed: home);
---nil, err with the reason when there is none.
---```lua
---local solutions, err = kin.ik({x = 250, y = 100, z = 50, roll = math.pi, pitch = 0, yaw = 0})
---if solutions then assert(arm.move_j(solutions[1])) else log.warn(err) end
---```
---@param pose Pose|number[]
---@param opts? {seed?: Joints, flange?: boolean, numeric?: boolean}
---@return Joints[]|nil solutions
---@return armlab.Error|nil err (kinds: unreachable)
function kin.ik(pose, opts) end

---True (and a wrist yaw that works) if a top-down grasp at (x, y, z) mm has an IK solution
---within the joint limits; nil, err (kind unreachable) otherwise.
---```lua
---local ok, yaw = kin.reachable(300, -150, 19)
---if ok then log.info("reachable, wrist yaw " .. yaw) end
---```
---@param x number mm
---@param y number mm
---@param z number mm
---@return true|nil ok
---@return number|armlab.Error yaw_or_err (kinds: unreachable)
function kin.reachable(x, y, z) end

---FK by a firmware DH list (28 floats, from arm.firmware_dh()) chained by our code, in the
---robot's firmware convention.
---```lua
---local dh = arm.firmware_dh()
---if dh then log.info(kin.distance(kin.fk_firmware(arm.joints(), dh), kin.fk(arm.joints()))) end
---```
---@param q Joints
---@param list number[]
---@param opts? {flange?: boolean}
---@return Pose
function kin.fk_firmware(q, list, opts) end

---FK by URDF-style joint origins: opts.origins (e.g. arm.calibration()) or the config's [urdf].
---```lua
---local origins = arm.calibration()
---if origins then local p = kin.fk_urdf(arm.joints(), {origins = origins}) end
---```
---@param q Joints
---@param opts? {origins?: number[][], flange?: boolean}
---@return Pose
function kin.fk_urdf(q, opts) end

---The 4×4 matrix of a pose.
---```lua
---local T = kin.pose_to_matrix({x = 100, y = 0, z = 50, roll = math.pi, pitch = 0, yaw = 0})
---```
---@param pose Pose|number[]
---@return number[][]
function kin.pose_to_matrix(pose) end

---The pose of a 4×4 matrix.
---```lua
---local p = kin.matrix_to_pose(kin.fk_matrix(arm.joints()))
---```
---@param T number[][]
---@return Pose
function kin.matrix_to_pose(T) end

---Angle (rad) of the rotation between two poses' orientations.
---```lua
---local rad = kin.rotation_error(kin.fk(arm.joints()), kin.fk_dh(arm.joints()))
---```
---@param a Pose|number[]
---@param b Pose|number[]
---@return number
function kin.rotation_error(a, b) end

---Distance (mm) between two poses' positions.
---```lua
---local mm = kin.distance(arm.pose(), {x = 250, y = 0, z = 100, roll = math.pi, pitch = 0, yaw = 0})
---```
---@param a Pose|number[]
---@param b Pose|number[]
---@return number
function kin.distance(a, b) end

time = {}

---Station time (s): virtual in the simulator.
---```lua
---local t0 = time.now()
---assert(arm.home())
---log.info(string.format("home took %.2f s", time.now() - t0))
---```
---@return number
function time.now() end

---Wait this many seconds of station time.
---```lua
---local done = false
---dash.key("s", "stop waiting", function() done = true end)
---while not done do time.sleep(0.05) end
---```
---@param seconds number
---@return true
function time.sleep(seconds) end

log = {}

---A detail line (DEBUG, dimmed on the dashboard): how something was done, not news.
---```lua
---log.debug("tried branch", 3)
---```
---@param ... any
function log.debug(...) end

---An info line (shown with your file:line).
---```lua
---log.info("picked", 2, "blocks")
---```
---@param ... any
function log.info(...) end

---A warning line.
---```lua
---local ok, err = calib.from_tags()
---if not ok then log.warn(err) end
---```
---@param ... any
function log.warn(...) end

---An error line (does not stop the task; raise with error() for that).
---```lua
---log.error("the red block is missing")
---```
---@param ... any
function log.error(...) end

---@class RobotConfig
---@field name string
---@field description string
---@field joints string[] joint names
---@field limits {min: number, max: number, speed: number, accel: number}[] rad, rad/s, rad/s²
---@field poses table<string, Joints> named poses (home, zero, ...)
---@field tool_offset number[] grasp point in the flange frame, mm
---@field workspace? {min: number[], max: number[]} mm
---@field gripper? GripperConfig the gripper's geometry ([gripper] of the robot config)

---@class GripperConfig
---@field stroke_mm number full opening: the widest piece the jaws take
---@field finger_thick_mm number a finger's thickness across the jaws
---@field finger_wide_mm number a finger's width along the jaws' faces
---@field finger_tip_mm number how far the fingertips reach past the grasp point along tool z
---@field finger_len_mm number a finger's length from its tip to the palm
---@field palm_len_mm number the palm from the fingers' root up to the flange
---@field palm_depth_mm number the palm along the jaws' faces (tool x)
---@field palm_width_mm number the palm across the jaws (tool y)

---@class WorkcellTag
---@field id integer tag id (tagStandard41h12)
---@field x number centre on the board (mm)
---@field y number
---@field yaw number rotation of the tag's image about z (rad; 0 = its "up" along world +y)
---@field size number side of the detected square (mm)

---The workcell (config/workcell.toml): the one place board, tags and cube sizes are written.
---@class WorkcellConfig
---@field board {x: number[], y: number[], grid: number, line_width: number, grid_origin: number[]} extent {min, max}, grid pitch and a point the grid lines pass through (mm)
---@field tag_family string
---@field tag_size number the side the tags are printed at (mm)
---@field tags WorkcellTag[]
---@field cubes {large: number, small: number, threshold: number} cube sides (mm); a side above threshold is large
---@field colours string[] the block colours in rainbow order (red first)

---Read-only view of the loaded configuration.
---@class Config
---@field robot RobotConfig
---@field workcell WorkcellConfig
config = {}

data = {}

---Save a table as `<name>.json` (or `.toml`) under the data directory, atomically.
---```lua
---assert(data.save("waypoints.json", {version = 1, waypoints = {arm.joints()}}))
---```
---@param name string plain file name
---@param value table
---@return true|nil ok
---@return armlab.Error|nil err (kinds: file)
function data.save(name, value) end

---Load a table saved with data.save; nil, err if missing or unreadable.
---```lua
---local saved, err = data.load("waypoints.json")
---if not saved then log.warn(err) end
---```
---@param name string
---@return table|nil value
---@return armlab.Error|nil err (kinds: file)
function data.load(name) end

---Save rows (tables of values; the first is usually the header) as `<name>.csv`, atomically.
---```lua
---assert(data.save_csv("errors.csv", {{"joint", "error_mm"}, {1, 0.12}, {2, 0.08}}))
---```
---@param name string ends in .csv
---@param rows any[][]
---@return true|nil ok
---@return armlab.Error|nil err (kinds: file)
function data.save_csv(name, rows) end

---True if the data file exists.
---```lua
---if data.exists("calibration.json") then log.info("calibrated before") end
---```
---@param name string
---@return boolean
function data.exists(name) end

dash = {}

---Registers a dashboard key: `fn` runs when it is pressed (in the dashboard or an attached
---`--control` client). One character, not one the station keeps (space r p o c t q v ?: an
---error names them). While the task runs its keys win over the dashboard's own, so `g` and `b`
---(pick-and-place, detect blocks when no task runs) can be taken. The handler runs outside the
---task's coroutine: a call that moves the arm or waits (move_j, jog, sleep, cam.frame, …) raises
---there; set a flag and let the task act on it. It may not resume the task's coroutine either.
---```lua
---local go = false
---dash.key("p", "pick the next block", function() go = true end)
---```
---@param key string
---@param label string shown in the key help
---@param fn fun(key: string)
function dash.key(key, label, fn) end

---Shows a value in the dashboard's script panel.
---```lua
---dash.set("blocks left", 3)
---```
---@param name string
---@param value any
function dash.set(name, value) end

cam = {}

---Takes a new frame (and finds the tags in it); returns a summary, or nil, err without a camera.
---`seq` counts the camera's frames (on the real clock a streaming camera takes them by itself, so
---it grows between calls); `fps` is the rate it takes them at. Tags are searched for around
---those last seen (the whole frame when one of them is missing, and every 15th frame); a tag
---that has just come into view elsewhere, such as a tag the arm has carried there, is found at
---once with `full_search = true` (a slower search). `frames = n` (1–30; the workcell's
---`[vision] frames` if absent, 1 by default) fuses n frames of a still scene into one: the depth
---of each pixel is their median, its colour their mean, which takes a noisy depth sensor's
---noise down by about half at 5 frames. The arm must be still while they are taken: if it
---moves, the call fails with kind `camera` and says which joint moved.
---```lua
---local f, err = cam.frame()
---if f then log.info(f.width .. "×" .. f.height .. ", " .. f.tags .. " tags at " .. f.t .. " s") end
---local moved = cam.frame({ full_search = true })
---local steady = cam.frame({ frames = 5 })
---```
---@param opts? {full_search: boolean|nil, frames: integer|nil}
---@return {width: integer, height: integer, t: number, seq: integer, tags: integer, fps: number, frames: integer}|nil frame
---@return armlab.Error|nil err (kinds: no_camera, camera)
function cam.frame(opts) end

---Tags in the current frame: id, centre {u, v} and corners {{u, v} ×4: bottom-left,
---bottom-right, top-right, top-left of the tag} (px, OpenCV convention), decision margin, and
---`hidden`: the bits not read because something stands over them (a board tag partly hidden by
---a block beside it, found where the other tags put it; 0 for a tag read whole).
---```lua
---for _, t in ipairs(assert(cam.tags())) do log.info("tag " .. t.id) end
---```
---@return {id: integer, centre: number[], corners: number[][], margin: number, hidden: integer}[]|nil tags
---@return armlab.Error|nil err (kinds: no_camera, camera)
function cam.tags() end

---World point (mm) seen at pixel (u, v), from depth (median of the valid neighbours unless
---opts.exact) and the calibration, with the depth correction when fitted.
---```lua
---local x, y, z = cam.pixel_to_world(640, 360)
---if x then log.info(string.format("(%.1f, %.1f, %.1f) mm", x, y, z)) else log.warn(y) end
---```
---@param u number px
---@param v number px
---@param opts? {exact?: boolean}
---@return number|nil x mm
---@return number|armlab.Error|nil y mm, or the error (kinds: no_camera, camera, not_calibrated, out_of_view)
---@return number|nil z mm
function cam.pixel_to_world(u, v, opts) end

---The camera depth (mm) at pixel (u, v) (sub-pixel: the nearest pixel's), the median of the
---valid neighbours unless opts.exact, with the board's depth correction when fitted.
---```lua
---local d = cam.depth_at(640, 360)
---```
---@param u number px
---@param v number px
---@param opts? {exact?: boolean}
---@return number|nil depth mm
---@return armlab.Error|nil err (kinds: no_camera, camera, out_of_view)
function cam.depth_at(u, v, opts) end

---Pixel (u, v) of a world point (mm) through the calibration.
---```lua
---local u, v = cam.world_to_pixel(250, 0, 0)
---if u then log.info(string.format("(250, 0, 0) mm is seen at pixel (%.0f, %.0f)", u, v)) end
---```
---@param x number
---@param y number
---@param z number
---@return number|nil u
---@return number|armlab.Error|nil v, or the error (kinds: no_camera, not_calibrated, out_of_view)
function cam.world_to_pixel(x, y, z) end

---Saves the current frame as a PNG under the data directory: rgb, depth (16-bit), tags (the
---detections drawn on it), workspace (the top-down view), grid (the board's grid intersections
---projected through the calibration) or zmap (the board plane's height error, ±2 mm blue–white–red, 8 px cells).
---```lua
---assert(cam.save_image("grid", "grid.png"))
---```
---@param kind "rgb"|"depth"|"tags"|"workspace"|"grid"|"zmap"
---@param name string plain file name ending in .png
---@return true|nil ok
---@return armlab.Error|nil err (kinds: no_camera, camera, not_calibrated, vision, file)
function cam.save_image(kind, name) end

calib = {}

---Calibrates the camera from the board's AprilTags (solvePnP on their corners); saves it.
---On failure (nil, err) the previous calibration is kept and err says why; a calibration
---that could not be saved is in use but returns nil, err (kind file).
---```lua
---local ok, message = calib.from_tags()
---if not ok then error(message, 0) end
---log.info(message)
---```
---@return true|nil ok
---@return string|armlab.Error message the summary, or why not (kinds: no_camera, camera, calibration, file)
function calib.from_tags() end

---Calibrates the working volume from poses of the arm holding the tagged fixture: the commanded
---joints, the fixture's centre pixel and its camera depth (fixture.observe gives both), fitted
---jointly with the board's tag corners for the camera's pose, the depth above the board (a range
---scale s: the camera reads z + s·(z − z_board)) and the arm's sag (a zero offset and a compliance
---per joint, on the robot config's link masses). opts.point: the fixture's centre in the tool
---frame (default {60, 0, 0} mm). Saves sag.json and the refitted camera (calibration.json) in the
---data directory (atomically, unless opts.save is false); from then on the arm's moves,
---kin.fk{compensated = true}, kin.compensate and cam.pixel_to_world use them. At least 12 poses
---(30 or more, over the reach and at several heights and wrist angles, give a good fit); needs
---calib.from_tags() first. A fit that could not be saved is in use but returns nil, err (kind
---file) with err.fit.
---```lua
----- poses: {q = joints, pixel = {u, v}, depth = mm} of a tag the arm holds, many of them
---local fit, err = calib.volume(poses, {save = true})
---```
---@param poses {q: Joints, pixel: number[], depth: number}[]
---@param opts? {point?: number[], save?: boolean}
---@return {poses: integer, before_rms_mm: number, before_max_mm: number, rms_mm: number, max_mm: number, leave_out_rms_mm: number, residuals_mm: number[], offsets: number[], compliance: number[], depth_scale: number, camera_shift_mm: number, camera_turn_mrad: number, board_rms_px: number, fixture_rms_px: number, depth_rms_mm: number}|nil fit
---@return armlab.Error|nil err (kinds: no_camera, not_calibrated, calibration, file)
function calib.volume(poses, opts) end

---Fits the depth-bias correction on the board plane (after calib.from_tags()).
---```lua
---local ok, report = calib.fit_depth()
---log.info(ok and report or ("no depth correction: " .. report))
---```
---@return true|nil ok
---@return string|armlab.Error message the summary, or why not (kinds: no_camera, camera, not_calibrated, calibration)
function calib.fit_depth() end

---Fits the colour windows to the station's light (after calib.from_tags(); better after
---calib.fit_depth()), with a block of each of the palette's colours on the board and the arm out
---of view: a warm or cold light moves a paint's hue (yellow toward orange, purple toward red),
---and this moves each window onto its paint. Saved to `data/colours.json`, used from now on and
---loaded when the station starts; delete the file to go back to the workcell's windows.
---```lua
---local fitted, err = calib.colours()
---if fitted then log.info("yellow now " .. fitted.yellow.hue[1] .. "-" .. fitted.yellow.hue[2]) end
---```
---@return table<string, {hue: number[], was: number[], peak: number, pixels: integer}>|nil fitted by colour name: the window's hues from, to (OpenCV's 0–180), before the fit, where its paint's hues pile up, and how many pixels
---@return armlab.Error|nil err (kinds: no_camera, camera, not_calibrated, calibration, file)
function calib.colours() end

---The world → camera matrix (4×4, mm), or nil, err.
---```lua
---local T = calib.extrinsics()
---if T then log.info(string.format("the world origin is %.0f mm in front of the camera", T[3][4])) end
---```
---@return number[][]|nil T
---@return armlab.Error|nil err (kinds: not_calibrated)
function calib.extrinsics() end

---@class IntrinsicsComparison
---@field name string fx, fy, cx, cy, k1, k2, p1, p2, k3
---@field fit number
---@field camera number the camera's own (factory or current) value
---@field diff number fit − camera
---@field percent number|nil per cent of the camera's value (nil when that is 0)

---@class IntrinsicsResult
---@field fx number px
---@field fy number px
---@field cx number px
---@field cy number px
---@field dist number[] k1, k2, p1, p2, k3 (OpenCV's order; k3 is held at 0)
---@field rms_px number reprojection error over the views used
---@field per_view_px number[] each view's error (px; a dropped view's in the last fit that used it)
---@field dropped integer[] views left out as outliers (error above drop_limit_px)
---@field drop_limit_px number the error above which a view was left out (px): drop_above_px, or 3× the median view's and at least 0.25
---@field views integer views captured
---@field compare IntrinsicsComparison[]
---@field distortion_diff_px number largest difference from the camera's own distortion over the image

---Captures a view of the printed checkerboard (a fresh frame; findChessboardCorners +
---cornerSubPix) for intrinsic calibration. A different pattern starts a new set of views.
---```lua
---local found, views = calib.checkerboard({cols = 9, rows = 6, square = 25})
---if found then log.info(views .. " views") else log.info(views) end
---```
---@param opts? {cols?: integer, rows?: integer, square?: number} inner corners (default 9 × 6) and square (mm, default 25)
---@return true|nil found
---@return integer|armlab.Error views_or_err the number of views so far, or why none was found (kinds: no_camera, camera, vision, calibration)
function calib.checkerboard(opts) end

---The number of views captured; `calib.views(true)` forgets them.
---```lua
---calib.views(true) -- start again
---```
---@param clear? boolean
---@return integer n
function calib.views(clear) end

---Fits the intrinsics over the captured views (calibrateCamera, on its own thread; waits),
---compares them with the camera's own and saves them to intrinsics.json (unless save = false;
---fitted but not saved: nil, err with err.fit). Views whose error is an outlier (over 3× the
---median view's and 0.25 px, or over drop_above_px when given) are left out and the fit is
---made again, until none is left.
---```lua
---local result, err = calib.intrinsics({save = true})
---if result then log.info(string.format("rms %.3f px", result.rms_px)) end
---```
---@param opts? {drop_above_px?: number, save?: boolean} a fixed outlier limit (px) instead of the median rule
---@return IntrinsicsResult|nil fit
---@return armlab.Error|nil err (kinds: no_camera, calibration, file)
function calib.intrinsics(opts) end

---RMS reprojection error of the calibration (px), or nil, err.
---```lua
---local px = calib.reprojection_error()
---```
---@return number|nil px
---@return armlab.Error|nil err (kinds: not_calibrated)
function calib.reprojection_error() end

---The same field names and meanings as world.blocks()' WorldPiece: size is the class name,
---side_mm the side, z the top face.
---@class Block
---@field colour string red, orange, yellow, green, blue, purple (or "unknown")
---@field size "large"|"small"|nil the cube's size class; nil for a distractor
---@field side_mm number the side of its size class (config.workcell.cubes), for a piece that is no block the mean measured side of its top (mm)
---@field x number centre of the top face (mm)
---@field y number
---@field z number height of the top face above the board (mm)
---@field yaw number yaw of its faces (rad, 0 to pi/2)
---@field length number the top face's longer side (mm)
---@field width number its shorter side (mm)
---@field long_yaw number direction of the longer side (rad, -pi/2 to pi/2): take a long piece across it
---@field level integer blocks under it (0 = on the board)
---@field grabbable boolean the gripper can take it now
---@field why string|nil why it is not grabbable (nil when it is)
---@field covered boolean something stands on it
---@field occluded boolean part of it may be behind the arm: its centre and size are not to be trusted (motion.clear_view() and look again)
---@field hidden number share of its top hidden by a taller piece beside it (0-1, 0 when all of it shows): its centre is then from the sides that show
---@field confidence number fraction of its face's pixels in its colour window
---@field distractor string|nil why it is not a block (only with all = true)

vision = {}

---Blocks in a fresh frame (needs calib.from_tags(); uses calib.fit_depth() if done).
---Covered blocks and distractors are left out unless opts.all is true. `frames = n` fuses n
---frames of a still scene first, as cam.frame does (the workcell's `[vision] frames` if absent).
---```lua
---for _, b in ipairs(assert(vision.blocks())) do
---  log.info(string.format("%s %s at (%.0f, %.0f, %.0f)", b.colour, b.size, b.x, b.y, b.z))
---end
---local steady = vision.blocks({ frames = 5 })
---```
---@param opts {region: number[]|nil, all: boolean|nil, frames: integer|nil}|nil region = {x_min, y_min, x_max, y_max} (mm)
---@return Block[]|nil blocks
---@return armlab.Error|nil err (kinds: no_camera, camera, not_calibrated, vision)
function vision.blocks(opts) end

---Every piece the last look found (vision.blocks() or the dashboard's b; covered blocks and
---distractors too), with no new frame: what motion.place checks its destination against. An
---empty list before any look or without a camera.
---```lua
---local seen, look = vision.last()
---for _, b in ipairs(seen) do log.info(b.colour .. " seen at z " .. b.z .. " in look " .. look) end
---```
---@return Block[] blocks
---@return integer look the look's number (1 for the first; 0 before any)
function vision.last() end

---Whether the arm may hide the world point (x, y, z) (mm; z = 0, the board, if not given) in the
---current frame: the arm's links and gripper where its joints were when the frame was taken, with
---a margin. A block looked for and not found there may be behind the arm.
---```lua
---if vision.hidden(250, 0, 19) then log.info("the arm hides that spot") end
---```
---@param x number mm
---@param y number mm
---@param z number|nil mm
---@return boolean|nil hidden
---@return armlab.Error|nil err (kinds: no_camera, not_calibrated, vision)
function vision.hidden(x, y, z) end

---Writes the annotated frame to NAME.png and the detector's masks to NAME_masks.png in the data
---directory.
---```lua
---assert(vision.save_debug("blocks_debug.png"))
---```
---@param name string plain file name ending in .png
---@return true|nil ok
---@return armlab.Error|nil err (kinds: no_camera, camera, not_calibrated, file)
function vision.save_debug(name) end

---The same field names and meanings as vision.blocks()' Block, plus what only the simulator
---knows (id, shape, base_z, held).
---@class WorldPiece
---@field id integer
---@field colour string
---@field shape "cube"|"cylinder"|"semicircle"|"wedge"|"arch"|"post"
---@field size "large"|"small"|nil a cube's size class; nil for other shapes
---@field side_mm number a cube's side, or the characteristic size of another shape (mm)
---@field x number centre of its footprint (mm)
---@field y number
---@field z number its top face (mm)
---@field base_z number its bottom (mm)
---@field yaw number rad
---@field held boolean in the gripper

world = {}

---The simulator's pieces as they really are (ground truth; simulator only).
---```lua
---for _, b in ipairs(world.blocks()) do log.info(b.colour .. " " .. b.size .. " at z " .. b.z) end
---```
---@return WorldPiece[]|nil pieces
---@return armlab.Error|nil err (kinds: world)
function world.blocks() end

---Adds a piece; it falls onto whatever is under its centre (or is moved off what it would cut
---into). A world holds at most 600 pieces: past that, nil and the reason.
---```lua
---world.spawn({colour = "red", size = "large", x = 250, y = 100, yaw = 0})
---```
---@param spec {colour: string, size: "large"|"small"|number|nil, shape: string|nil, x: number, y: number, z: number|nil, yaw: number|nil}
---@return integer|nil id
---@return armlab.Error|nil err (kinds: world)
function world.spawn(spec) end

---Replaces the pieces with a random scene (6–12 blocks unless opts say otherwise).
---```lua
---world.reset(7, {blocks = 6, max_stack = 2})
---```
---@param seed integer
---@param opts {blocks: integer|integer[]|nil, max_stack: integer|nil, distractors: integer|nil, colours: string[]|nil, sizes: string[]|nil}|nil
---@return integer|nil count
---@return armlab.Error|nil err (kinds: world)
function world.reset(seed, opts) end

---Replaces the pieces with config/scenes/NAME.toml.
---```lua
---assert(world.load("three_high"))
---```
---@param name string
---@return integer|nil count
---@return armlab.Error|nil err (kinds: file, world)
function world.load(name) end

---Removes every piece.
---```lua
---world.clear()
---```
function world.clear() end

---Puts a printed checkerboard in the simulated gripper (its printed side facing back along the
---tool: up when the tool points down), for intrinsic calibration. The jaws hold it by a tab at
---its edge, so its centre is out along the tool's x; returns where, in the tool frame (mm).
---```lua
---local centre = world.hold_checkerboard({cols = 9, rows = 6, square = 25})
---```
---@param opts? {cols?: integer, rows?: integer, square?: number} default 9 × 6 inner corners of 25 mm
---@return number[]|nil centre {x, y, z} of the board in the tool frame (mm)
---@return armlab.Error|nil err (kinds: world)
function world.hold_checkerboard(opts) end

---Takes the checkerboard out of the gripper.
---```lua
---world.drop_checkerboard()
---```
function world.drop_checkerboard() end

---Puts the tagged fixture of Checkpoint 2's 3-D accuracy study in the gripper: tagStandard41h12
---tag `id` (default 5), `size` mm between its outer black corners (default config.workcell.tag_size), its centre at
---`offset` in the tool frame (default {60, 0, 0}: beside the grasp point, out from between the
---jaws), face up when the tool points down.
---```lua
---world.hold_tag({id = 5, size = 25})
---```
---@param opts? {id?: integer, size?: number, offset?: number[]}
---@return true|nil ok
---@return armlab.Error|nil err (kinds: world)
function world.hold_tag(opts) end

---Takes the tagged fixture out of the gripper.
---```lua
---world.drop_tag()
---```
function world.drop_tag() end

---Collisions (gripper or held piece entering another piece or the board) so far.
---```lua
---if (world.collisions() or 0) > 0 then log.warn("something was hit") end
---```
---@return integer|nil n
---@return armlab.Error|nil err (kinds: world)
function world.collisions() end

---Where the simulated tool point really is (mm): with the workcell's `[sim] arm_sag` on, the
---arm gives way under gravity and this differs from arm.pose() (FK of the commanded joints).
---```lua
---local real = world.tool()
---log.info(string.format("the tool sags %.1f mm", arm.pose().z - real.z))
---```
---@return {x: number, y: number, z: number}
function world.tool() end

check = {}

---One criterion of an acceptance check (scripts/checks/*.lua): printed as a PASS/FAIL/SKIP
---line, written to the report, and counted for `armlab check`'s exit code.
---```lua
---local err = kin.distance(kin.fk_dh(arm.joints()), kin.fk_pox(arm.joints()))
---check.criterion("DH vs PoX", err < 1e-6, string.format("%.2g mm", err), "< 1e-6 mm", "the two FK formulations agree")
---```
---@param name string what is checked
---@param pass boolean|nil true, false, or nil when it does not apply here
---@param measured string the measured value with its unit
---@param threshold string what was wanted
---@param meaning? string what it means, for people
function check.criterion(name, pass, measured, threshold, meaning) end

---A table for the check's report.
---```lua
---check.table("reach", {"x", "y", "reachable"}, {{250, 0, "yes"}, {500, 0, "no"}})
---```
---@param title string
---@param header string[]
---@param rows any[][]
function check.table(title, header, rows) end

---A plotted figure for the report, written as a PNG to the data directory (drawn on its own
---thread; the task waits). kind and spec:
---  "histogram": {title, x_label, values = {...}, bins = 30}
---  "scatter":   {title, y_label, panels = {{label, x = {...}, y = {...}}, ...}} (a panel per joint)
---  "matrix":    {title, rows = {...}, cols = {...}, counts = {{...}, ...}} (rows truth, columns detected)
---  "map":       {title, x = {from, to}, y = {from, to}, step, map = {{bool, ...}, ...} (map[j][i] at
---               x0 + i·step, y0 + j·step), marks = {{x, y, label}, ...}}
---  "field":     {title, unit, x = {from, to}, y = {from, to}, step, panels = {{label, values =
---               {{number|false, ...}, ...}}, ...}} (1–4 maps of a value side by side on one
---               white → red scale; values[j][i] at x0 + i·step, y0 + j·step; false: not measured)
---```lua
---assert(check.figure("histogram", "errors.png", {title = "FK error", x_label = "mm", values = {0.1, 0.2, 0.15}}))
---```
---@param kind "histogram"|"scatter"|"matrix"|"map"|"field"
---@param file string a plain file name ending in .png
---@param spec table
---@return true|nil ok
---@return armlab.Error|nil err (kinds: file)
function check.figure(kind, file, spec) end

---The caption of a figure in the data directory (one a check wrote with cam.save_image).
---```lua
---check.caption("grid.png", "the grid crosses projected through the calibration")
---```
---@param file string
---@param caption string
function check.caption(file, caption) end

---Raw data for the report as CSV in the data directory (written atomically).
---```lua
---check.csv("errors.csv", {"joint", "error_mm"}, {{1, 0.12}, {2, 0.08}})
---```
---@param file string a plain file name ending in .csv
---@param header string[]
---@param rows any[][]
---@return true|nil ok
---@return armlab.Error|nil err (kinds: file)
function check.csv(file, header, rows) end
