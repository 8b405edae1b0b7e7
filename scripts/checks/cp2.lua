-- Checkpoint 2 acceptance (`armlab check cp2`): FK (zero pose, DH against PoX), the vendor's
-- FK where there is one, and the camera: tags, extrinsics, pixel → world at the grid
-- intersections, the depth-bias correction, and the top-down view.
local fkstats = require("fkstats")
local motion = require("motion")
local fixture = require("fixture")
local ctx = ...
local args = (ctx and ctx.args) or {}

-- 2.1: the zero pose, against each arm's published figure: the Lite 6 lab text's FK(0) of the
-- flange, the RX200's M (Interbotix's mr_descriptions.py: ee_gripper_link at q = 0).
local published = {
  lite6 = { 87, 0, 154.2, "the lab text's FK(0)" },
  rx200 = { 408.575, 0, 304.57, "Interbotix's M" },
}
local zeros = {}
for j = 1, #config.robot.joints do zeros[j] = 0 end
local z = kin.fk_dh(zeros, { flange = true })
local want = published[config.robot.name]
if want then
  local dz = kin.distance(z, { x = want[1], y = want[2], z = want[3], roll = z.roll, pitch = z.pitch, yaw = z.yaw })
  check.criterion(string.format("zero pose (%g, %g, %g)", want[1], want[2], want[3]), dz < 0.01,
    string.format("(%.3f, %.3f, %.3f) mm", z.x, z.y, z.z), "within 0.01 mm", "FK by DH at q = 0 against " .. want[4])
else
  check.criterion("zero pose", nil, string.format("(%.3f, %.3f, %.3f) mm", z.x, z.y, z.z), "a published figure",
    "no published zero pose for robot " .. config.robot.name)
end

-- 2.3: DH against PoX over random configurations within the limits.
math.randomseed(tonumber(args.seed or "1"))
local n = 500
local pos, rot, joints = {}, {}, {}
for j = 1, #config.robot.joints do joints[j] = {} end
for i = 1, n do
  local q = {}
  for j, lim in ipairs(config.robot.limits) do
    q[j] = lim.min + (lim.max - lim.min) * math.random()
    joints[j][i] = q[j]
  end
  local a, b = kin.fk_dh(q, { flange = true }), kin.fk_pox(q, { flange = true })
  pos[i], rot[i] = kin.distance(a, b), math.deg(kin.rotation_error(a, b))
  if i % 100 == 0 then time.sleep(0) end
end
local sp, sr = fkstats.summary(pos), fkstats.summary(rot)
-- Which row: an error in DH row k is fixed in link k's frame, so the error vector moves with
-- joints 1..k and not with the joints after k. The last joint that moves it names the row.
local function error_vector(q)
  local a, b = kin.fk_dh(q, { flange = true }), kin.fk_pox(q, { flange = true })
  return { a.x - b.x, a.y - b.y, a.z - b.z }
end
local function row_hint()
  local q = {}
  for j, lim in ipairs(config.robot.limits) do q[j] = 0.5 * (lim.min + lim.max) + 0.3 * j / #config.robot.limits end
  local e = error_vector(q)
  for j = #q, 1, -1 do
    local q2 = {}
    for i, v in ipairs(q) do q2[i] = v end
    q2[j] = q2[j] + 0.5
    local e2 = error_vector(q2)
    if math.sqrt((e2[1] - e[1]) ^ 2 + (e2[2] - e[2]) ^ 2 + (e2[3] - e[3]) ^ 2) > 1e-6 then
      -- A row's a, α and offset act after its joint turns; its d acts along the axis of the
      -- joint before it (Rz leaves z alone), so a d error shows up one row early.
      if j < #q then
        return string.format("the error moves with joints 1–%d only: check DH row %d (a, α, offset) or row %d (d)", j, j, j + 1)
      end
      return string.format("the error moves with every joint: check DH row %d (a, α, offset) or the tool offset", j)
    end
  end
  return "the error does not move with any joint: check row 1's d (the base height)"
end
local hint = table.concat(fkstats.hints(pos, joints), "; ")
if sp.max >= 1e-6 then hint = row_hint() .. "; " .. hint end
check.criterion("DH and PoX agree (position)", sp.max < 1e-6,
  string.format("max %.2e mm, mean %.2e mm over %d", sp.max, sp.mean, n), "< 1e-6 mm", hint)
check.criterion("DH and PoX agree (orientation)", sr.max < 1e-6,
  string.format("max %.2e°", sr.max), "< 1e-6°", "rotation angle of R_dhᵀ R_pox")

-- The FK error figures of Task 2.2 (a histogram, and the error against each joint) and the
-- raw data as CSV: against the vendor's solver where there is one, else DH against PoX.
local function fk_figures(errors, qs, what)
  local ok1, e1 = check.figure("histogram", "cp2_fk_error_hist.png", {
    title = "FK position error, " .. what, x_label = "position error (mm)", values = errors, bins = 30 })
  local panels = {}
  for j = 1, #config.robot.limits do
    local xs, ys = {}, {}
    for i, q in ipairs(qs) do xs[i], ys[i] = q[j], errors[i] end
    panels[j] = { label = string.format("q%d (rad)", j), x = xs, y = ys }
  end
  local ok2, e2 = check.figure("scatter", "cp2_fk_error_joints.png", {
    title = "FK position error against each joint, " .. what, y_label = "error (mm)", panels = panels })
  local rows, header = {}, {}
  for j = 1, #config.robot.limits do header[j] = "q" .. j .. "_rad" end
  header[#header + 1] = "error_mm"
  for i, q in ipairs(qs) do
    local r = {}
    for j = 1, #q do r[j] = string.format("%.6f", q[j]) end
    r[#r + 1] = string.format("%.6e", errors[i])
    rows[i] = r
  end
  local ok3, e3 = check.csv("cp2_fk.csv", header, rows)
  check.criterion("FK error figures", ok1 == true and ok2 == true and ok3 == true,
    "cp2_fk_error_hist.png, cp2_fk_error_joints.png, cp2_fk.csv", "written", e1 or e2 or e3 or what)
end

-- 2.2: the vendor's FK, where the arm has one.
local probe, why = arm.vendor_fk(arm.joints())
if not probe then
  check.criterion("vendor FK sweep", nil, "no vendor solver", "< 10 mm (lab)", why)
  local qs = {}
  for i = 1, n do
    qs[i] = {}
    for j = 1, #joints do qs[i][j] = joints[j][i] end
  end
  fk_figures(pos, qs, "DH against PoX (no vendor solver here)")
else
  local vp, vq = {}, {}
  for _ = 1, 200 do
    local q = {}
    for j, lim in ipairs(config.robot.limits) do q[j] = lim.min + (lim.max - lim.min) * math.random() end
    local v = arm.vendor_fk(q)
    if v then
      vp[#vp + 1] = kin.distance(v, kin.fk_dh(q, { flange = true }))
      vq[#vq + 1] = q
    end
  end
  local s = fkstats.summary(vp)
  check.criterion("vendor FK sweep", s.max < 10, string.format("max %.3f mm, mean %.3f mm over %d", s.max, s.mean, s.n),
    "< 10 mm", "our DH against get_forward_kinematics (the factory calibration explains 2–7 mm)")
  fk_figures(vp, vq, "our DH against the controller's get_forward_kinematics")
end

-- Without a camera (an arm checked on its own) the camera criteria do not apply. The arm is in
-- the picture: it goes out of the camera's way first.
assert(motion.clear_view())
local frame, ferr = cam.frame()
if not frame then
  check.criterion("camera", nil, "no camera", "a camera (--camera realsense on a station)",
    ferr .. ": tags, extrinsics, pixel → world and the 3-D study are left out")
  return
end

-- 2.4–2.5: tags and extrinsics, on an empty board (in the simulator the pieces are taken off;
-- on a real station, grid points near a block are left out below).
world.clear()
local tags, terr = cam.tags()
local ids = {}
for _, t in ipairs(tags or {}) do ids[#ids + 1] = t.id end
table.sort(ids)
check.criterion("tags found", #ids == 4 and ids[1] == 1 and ids[4] == 4, "ids " .. table.concat(ids, ", "),
  "1, 2, 3, 4", terr or "tagStandard41h12 at the board's corners")
local ok, message = calib.from_tags()
check.criterion("extrinsics from the tags", ok, message, "calibrated, reprojection < 1 px", "solvePnP (IPPE + LM) on 16 corners")
if not ok then return end
local err_px = calib.reprojection_error()
check.criterion("reprojection error", err_px < 1, string.format("%.3f px", err_px), "< 1 px", "the tags' corners")
local fitted, freport = calib.fit_depth()
check.criterion("depth-bias correction", fitted, freport, "fitted", "the board plane reads z = 0 after it")

-- 2.6–2.8: pixel → world at the grid intersections the camera sees.
local rows, errs, zerr = {}, {}, {}
local centre, edge = {}, {}
local blocks = vision.blocks({ all = true }) or {}
local function near_block(x, y)
  for _, b in ipairs(blocks) do
    if math.sqrt((b.x - x) ^ 2 + (b.y - y) ^ 2) < 45 then return true end
  end
  return false
end
-- Intersections the arm hides (its base's column, even with the arm out of the way) are left out.
local hidden_by_arm = 0
-- The grid's lines (config.workcell.board: its pitch and a point they pass through), inside
-- the board by a pitch, in front of the arm's base (x ≥ 0).
local board = config.workcell.board
local function lines(lo, hi, origin)
  local first = origin + board.grid * math.ceil((lo + board.grid - origin) / board.grid)
  local out = {}
  for v = first, hi - board.grid + 1e-9, board.grid do out[#out + 1] = v end
  return out
end
local xs = {}
for _, x in ipairs(lines(board.x[1], board.x[2], board.grid_origin[1])) do
  if x >= 0 then xs[#xs + 1] = x end
end
for _, x in ipairs(xs) do
  for _, y in ipairs(lines(board.y[1], board.y[2], board.grid_origin[2])) do
    local u, v = cam.world_to_pixel(x, y, 0)
    local behind = u and vision.hidden(x, y, 0)
    if behind then hidden_by_arm = hidden_by_arm + 1 end
    if u and u >= 3 and v >= 3 and u < 1277 and v < 717 and not near_block(x, y) and not behind then
      local wx, wy, wz = cam.pixel_to_world(u, v)
      if wx then
        local e = math.sqrt((wx - x) ^ 2 + (wy - y) ^ 2 + wz ^ 2)
        errs[#errs + 1] = e
        zerr[#zerr + 1] = math.abs(wz)
        -- "Centre": the middle half of the board each way.
        local cx, cy = 0.5 * (board.x[1] + board.x[2]), 0.5 * (board.y[1] + board.y[2])
        local hx, hy = 0.25 * (board.x[2] - board.x[1]), 0.25 * (board.y[2] - board.y[1])
        if math.abs(y - cy) <= hy and math.abs(x - cx) <= hx then centre[#centre + 1] = e else edge[#edge + 1] = e end
        rows[#rows + 1] = { x, y, wx - x, wy - y, wz }
      end
    end
  end
end
local se, sz = fkstats.summary(errs), fkstats.summary(zerr)
local sc, sg = fkstats.summary(centre), fkstats.summary(edge)
check.criterion("pixel → world at the grid", se.max < 2,
  string.format("max %.2f mm, mean %.2f mm at %d intersections", se.max, se.mean, se.n), "< 2 mm",
  string.format("centre mean %.2f / max %.2f mm, edge mean %.2f / max %.2f mm; %d behind the arm left out",
    sc.mean, sc.max, sg.mean, sg.max, hidden_by_arm))
check.criterion("board plane z", sz.max < 2, string.format("max |z| %.2f mm", sz.max), "< 2 mm",
  "the board reads z = 0 everywhere after the depth correction")
check.table("grid intersections: world → pixel → world (mm)", { "x", "y", "dx", "dy", "z" }, rows)
check.csv("cp2_grid.csv", { "x_mm", "y_mm", "dx_mm", "dy_mm", "z_mm" }, rows)
local saved = cam.save_image("workspace", "cp2_workspace.png")
check.criterion("top-down view", saved == true, saved and "cp2_workspace.png" or "not written", "written",
  "the homography view of the board (in the data directory)")
-- The figures of Task 2.8: the grid projected on the image, and the board plane's z error map.
local grid = cam.save_image("grid", "cp2_grid.png")
local zmap = cam.save_image("zmap", "cp2_zmap.png")
check.caption("cp2_workspace.png", "The board seen from above (the homography view)")
check.caption("cp2_grid.png", "2.8a: the board's grid intersections projected onto the camera image through the calibration")
check.caption("cp2_zmap.png", "2.8b: board-plane z error after the depth correction (8 px cells; blue −2 mm, white 0, red +2 mm)")
check.criterion("figures", grid == true and zmap == true, "cp2_grid.png, cp2_zmap.png", "written",
  "2.8a grid projection over the camera image; 2.8b board-plane z error (±2 mm, blue–white–red, 8 px cells)")
-- 2.8c: the 12-pose 3-D study. The gripper holds a fixture with AprilTag 5 on a bracket 60 mm
-- out along the tool's x; the arm puts the tag at 4 board locations × 3 heights; the camera's
-- estimate (the tag's centre pixel and its depth, through the calibration) is compared with
-- where the tag should be, two ways: where FK of the commanded joints puts it ("FK alone") and
-- where it was sent ("aimed": arm.move_to aims with the station's sag model, sag.json from
-- scripts/tasks/calibrate_volume.lua; without one the two are the same). In the simulator the
-- fixture is put in the gripper here; on a real station, clamp it in by hand and pass fixture=1.
local FIXTURE_ID, OFFSET = 5, 60
local held = world.hold_tag({ id = FIXTURE_ID, size = config.workcell.tag_size, offset = { OFFSET, 0, 0 } })
if not held and not args.fixture then
  check.criterion("12-pose 3-D accuracy study", nil, "no fixture", "mean and max, centre/edge, low/high",
    "put the tagged fixture (tag 5, 60 mm out along the tool's x) in the gripper and pass fixture=1")
  return
end
local aimed = kin.sag() ~= nil

--- The fixture sent to have its tag's centre at (tx, ty, tz): the camera's view of it, the
--- distance from where FK of the commanded joints puts the tag and from (tx, ty, tz) (mm); nil
--- if it is out of reach or not seen.
---@param tx number mm
---@param ty number mm
---@param tz number mm
---@return table|nil seen {x, y, z, fk = mm, aimed = mm}
local function sent_to(tx, ty, tz)
  -- The tool points down with yaw 0, so its x is the world's: the tool point is OFFSET mm
  -- short of the tag along x.
  local target = { x = tx - OFFSET, y = ty, z = tz, roll = math.pi, pitch = 0, yaw = 0 }
  if not (kin.ik(target, { seed = arm.joints() }) and arm.move_to(target)) then return nil end
  local wx, wy, wz = fixture.seen(FIXTURE_ID)
  if not wx then return nil end
  -- Where FK of the joints commanded puts the tag: the tool frame's x axis, OFFSET mm out.
  local m = kin.fk_matrix(arm.joints())
  local fx, fy, fz = m[1][4] + OFFSET * m[1][1], m[2][4] + OFFSET * m[2][1], m[3][4] + OFFSET * m[3][1]
  return {
    x = wx, y = wy, z = wz,
    fk = math.sqrt((wx - fx) ^ 2 + (wy - fy) ^ 2 + (wz - fz) ^ 2),
    aimed = math.sqrt((wx - tx) ^ 2 + (wy - ty) ^ 2 + (wz - tz) ^ 2),
  }
end

-- Two locations near the board's centre and two towards its edges, as far out as the arm
-- holds the fixture at z 250 (the RX200 reaches less far up there than the Lite 6).
local locations_for = {
  lite6 = {
    { name = "centre A", x = 250, y = 0, centre = true },
    { name = "centre B", x = 200, y = -120, centre = true },
    { name = "edge C", x = 330, y = 240, centre = false },
    { name = "edge D", x = 130, y = -300, centre = false },
  },
  rx200 = {
    { name = "centre A", x = 250, y = 0, centre = true },
    { name = "centre B", x = 200, y = -120, centre = true },
    { name = "edge C", x = 240, y = 150, centre = false },
    { name = "edge D", x = 130, y = -220, centre = false },
  },
}
local locations = locations_for[config.robot.name] or locations_for.lite6
local heights = { 50, 150, 250 }
local study, srows = { all = {}, fk = {}, centre = {}, edge = {}, low = {}, high = {} }, {}
local missing = {}
for _, loc in ipairs(locations) do
  for hi, height in ipairs(heights) do
    local seen = sent_to(loc.x, loc.y, height)
    if not seen then
      missing[#missing + 1] = string.format("%s z %d", loc.name, height)
    else
      local e = seen.aimed
      study.all[#study.all + 1] = e
      study.fk[#study.fk + 1] = seen.fk
      local part = loc.centre and study.centre or study.edge
      part[#part + 1] = e
      if hi == 1 then study.low[#study.low + 1] = e elseif hi == #heights then study.high[#study.high + 1] = e end
      srows[#srows + 1] = { loc.name, height, loc.x, loc.y, height, seen.x, seen.y, seen.z,
        seen.x - loc.x, seen.y - loc.y, seen.z - height, seen.fk, e }
    end
  end
end
local function ms(v)
  local st = fkstats.summary(#v > 0 and v or { 0 })
  return string.format("mean %.2f / max %.2f mm", st.mean, st.max)
end
local sa = fkstats.summary(#study.all > 0 and study.all or { math.huge })
check.criterion("12-pose 3-D accuracy study", #missing == 0 and sa.max < 5,
  string.format("%d of 12 poses, %s%s", #study.all, ms(study.all), aimed and " aimed" or " (FK alone: no sag.json)"),
  "all 12, max < 5 mm",
  string.format("FK alone %s; centre %s, edge %s; low (z 50) %s, high (z 250) %s%s", ms(study.fk), ms(study.centre),
    ms(study.edge), ms(study.low), ms(study.high),
    #missing > 0 and ("; tag not seen at " .. table.concat(missing, ", ")) or ""))
local header = { "location", "z", "sent x", "sent y", "sent z", "camera x", "camera y", "camera z", "dx", "dy", "dz",
  "FK alone error", "aimed error" }
check.table("2.8c: the 12-pose study, tag 5 where it was sent and as the camera sees it (mm)", header, srows)
check.csv("cp2_3d_study.csv", header, srows)

-- 2.8d: the same error over the board (z 50), before (FK alone) and after (aimed): a map.
local cells = { x = { 140, 380 }, y = { -240, 240 }, step = 60, z = 50 }
local before, after, fk_all, aimed_all = {}, {}, {}, {}
for y = cells.y[1], cells.y[2], cells.step do
  time.sleep(0) -- a row of moves at a time
  local brow, arow = {}, {}
  for x = cells.x[1], cells.x[2], cells.step do
    local seen = sent_to(x, y, cells.z)
    brow[#brow + 1] = seen and seen.fk or false
    arow[#arow + 1] = seen and seen.aimed or false
    if seen then fk_all[#fk_all + 1], aimed_all[#aimed_all + 1] = seen.fk, seen.aimed end
  end
  before[#before + 1], after[#after + 1] = brow, arow
end
world.drop_tag()
arm.home()
local panels = { { label = "FK alone", values = before } }
if aimed then panels[2] = { label = "aimed with the sag model (sag.json)", values = after } end
local drawn, derr = check.figure("field", "cp2_error_map.png", {
  title = "2.8d: the fixture's 3-D error over the board at z 50", unit = "mm",
  x = cells.x, y = cells.y, step = cells.step, panels = panels })
check.caption("cp2_error_map.png", "2.8d: the tag's 3-D error (camera against where it should be) over the board at z 50 mm: FK alone and aimed with the sag model")
check.criterion("error map over the board", drawn == true and #aimed_all > 0,
  string.format("%d cells: FK alone %s, aimed %s", #aimed_all, ms(fk_all), ms(aimed_all)),
  "drawn", drawn and "cp2_error_map.png" or tostring(derr))
