-- Checkpoint 2 acceptance (`armlab check cp2`): FK (zero pose, DH against PoX), the vendor's
-- FK where there is one, and the camera: tags, extrinsics, pixel → world at the grid
-- intersections, the depth-bias correction, and the top-down view.
local fkstats = require("fkstats")
local ctx = ...
local args = (ctx and ctx.args) or {}

-- 2.1: the zero pose.
local z = kin.fk_dh({ 0, 0, 0, 0, 0, 0 }, { flange = true })
local dz = kin.distance(z, { x = 87, y = 0, z = 154.2, roll = z.roll, pitch = z.pitch, yaw = z.yaw })
check.criterion("zero pose (87, 0, 154.2)", dz < 0.01,
  string.format("(%.3f, %.3f, %.3f) mm", z.x, z.y, z.z), "within 0.01 mm", "FK by DH at q = 0")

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

-- 2.2: the vendor's FK, where the arm has one.
local probe, why = arm.vendor_fk(arm.joints())
if not probe then
  check.criterion("vendor FK sweep", nil, "no vendor solver", "< 10 mm (lab)", why)
else
  local vp = {}
  for i = 1, 200 do
    local q = {}
    for j, lim in ipairs(config.robot.limits) do q[j] = lim.min + (lim.max - lim.min) * math.random() end
    local v = arm.vendor_fk(q)
    if v then vp[#vp + 1] = kin.distance(v, kin.fk_dh(q, { flange = true })) end
  end
  local s = fkstats.summary(vp)
  check.criterion("vendor FK sweep", s.max < 10, string.format("max %.3f mm, mean %.3f mm over %d", s.max, s.mean, s.n),
    "< 10 mm", "our DH against get_forward_kinematics (the factory calibration explains 2–7 mm)")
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
for x = 0, 400, 50 do
  for y = -400, 400, 50 do
    local u, v = cam.world_to_pixel(x, y, 0)
    if u and u >= 3 and v >= 3 and u < 1277 and v < 717 and not near_block(x, y) then
      local wx, wy, wz = cam.pixel_to_world(u, v)
      if wx then
        local e = math.sqrt((wx - x) ^ 2 + (wy - y) ^ 2 + wz ^ 2)
        errs[#errs + 1] = e
        zerr[#zerr + 1] = math.abs(wz)
        if math.abs(y) <= 200 and x >= 100 and x <= 300 then centre[#centre + 1] = e else edge[#edge + 1] = e end
        rows[#rows + 1] = { x, y, wx - x, wy - y, wz }
      end
    end
  end
end
local se, sz = fkstats.summary(errs), fkstats.summary(zerr)
local sc, sg = fkstats.summary(centre), fkstats.summary(edge)
check.criterion("pixel → world at the grid", se.max < 2,
  string.format("max %.2f mm, mean %.2f mm at %d intersections", se.max, se.mean, se.n), "< 2 mm",
  string.format("centre mean %.2f / max %.2f mm, edge mean %.2f / max %.2f mm", sc.mean, sc.max, sg.mean, sg.max))
check.criterion("board plane z", sz.max < 2, string.format("max |z| %.2f mm", sz.max), "< 2 mm",
  "the board reads z = 0 everywhere after the depth correction")
check.table("grid intersections: world → pixel → world (mm)", { "x", "y", "dx", "dy", "z" }, rows)
local saved = cam.save_image("workspace", "cp2_workspace.png")
check.criterion("top-down view", saved == true, saved and "cp2_workspace.png" or "not written", "written",
  "the homography view of the board (in the data directory)")
-- The figures of Task 2.8: the grid projected on the image, and the board plane's z error map.
local grid = cam.save_image("grid", "cp2_grid.png")
local zmap = cam.save_image("zmap", "cp2_zmap.png")
check.criterion("figures", grid == true and zmap == true, "cp2_grid.png, cp2_zmap.png", "written",
  "2.8a grid projection over the camera image; 2.8b board-plane z error (±2 mm, blue–white–red, 8 px cells)")
check.criterion("12-pose 3-D accuracy study", nil, "not run", "mean and max, centre/edge, low/high",
  "needs the tagged fixture in the gripper, which the simulator does not have yet")
