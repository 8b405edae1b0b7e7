-- Intrinsic calibration from a printed checkerboard (Checkpoint 1's camera calibration).
--
--   armlab run scripts/tasks/calibrate_intrinsics.lua --headless --speed max [--arg runs=3]
--       [--arg cols=9 --arg rows=6 --arg square=25] [--arg drop_above_px=0.5] [--arg max_views=36]
--
-- In the simulator the gripper holds the board and the arm presents it at up to 72 planned
-- poses (below); each view where the board is found is kept, and calib.intrinsics leaves out
-- views whose error marks them as outliers (a finger over a corner), saying which. With a real
-- camera and no arm to hold it, press k to capture a view while a person moves the board and
-- s to solve. Each run fits the intrinsics
-- (calibrateCamera), prints them against the camera's own, and saves them to intrinsics.json
-- (atomically); several runs give a mean and standard deviation, as the lab's reports do.
local ctx = ...
local args = (ctx and ctx.args) or {}
local pattern = {
  cols = tonumber(args.cols) or 9,
  rows = tonumber(args.rows) or 6,
  square = tonumber(args.square) or 25,
}
local runs = tonumber(args.runs) or 1
local drop = tonumber(args.drop_above_px)

-- In the simulator the gripper holds the board by a tab: where its centre is in the tool frame.
local in_sim = world.hold_checkerboard(pattern)
-- Where the gripper holds the board (tool frame, mm).
local mount = in_sim or { 0, 0, 0 }
-- Where the board's centre goes (mm) and how it is tilted (roll, pitch about the tool, rad).
-- The views are planned for coverage, not numbers: the board's centre at three places across
-- and three along the view, at two heights, each place seen tilted 34° four ways (towards and
-- away from the camera about both of the board's axes, turned a little so that the squares'
-- edges never line up with the pixels). A few dozen such views pin the focal lengths, the
-- centre and the distortion out to the image's corners better than hundreds from one tilt.
local spots = {}
local tilts = { { 0.6, 0, 0.3 }, { -0.6, 0, -0.3 }, { 0, 0.6, 0.5 }, { 0, -0.6, -0.5 } }
for _, z in ipairs({ 200, 330 }) do
  for _, x in ipairs({ 20, 220, 420 }) do
    for _, y in ipairs({ -260, 0, 260 }) do
      if kin.reachable(x - mount[1], y, z + mount[3]) then
        for _, t in ipairs(tilts) do
          spots[#spots + 1] = { x = x, y = y, z = z, roll = t[1], pitch = t[2], yaw = t[3] }
        end
      end
    end
  end
end

-- With max_views, an even subset of the poses (a quicker, slightly less exact calibration).
local max_views = tonumber(args.max_views)
if max_views and max_views < #spots then
  local subset = {}
  for i = 1, max_views do
    subset[i] = spots[math.floor((i - 1) * #spots / max_views) + 1]
  end
  spots = subset
end

local function present(s)
  -- Tool pointing down, tilted by (roll, pitch) from straight down; the tool stands back from
  -- the spot by the mount (its x along the tool's x, turned by the yaw; the tilt moves the
  -- board's centre a little off the spot, which only spreads the views).
  local c, sn = math.cos(s.yaw), math.sin(s.yaw)
  local pose = { x = s.x - mount[1] * c, y = s.y - mount[1] * sn, z = s.z + mount[3],
    roll = math.pi + s.roll, pitch = s.pitch, yaw = s.yaw }
  if not kin.ik(pose, { seed = arm.joints() }) then return nil end
  -- A joint move straight from the last view may swing the board out of the workspace on the
  -- way (the safety layer refuses it before anything moves): then go by home.
  local ok, moved = pcall(arm.move_to, pose)
  if ok then return moved end
  if not tostring(moved):find("rejected by the safety layer", 1, true) then error(moved, 0) end
  arm.home()
  return arm.move_to(pose)
end
local function capture_sim()
  local got, tried = 0, 0
  for i, s in ipairs(spots) do
    if present(s) then
      tried = tried + 1
      if calib.checkerboard(pattern) then got = got + 1 end
    end
    if i % 25 == 0 and i < #spots then
      log.info(string.format("pose %d of %d: the board found in %d of %d views so far", i, #spots, got, tried))
    end
  end
  return got, tried
end

local function capture_by_hand()
  local done, wanted = false, false
  dash.key("k", "capture view", function() wanted = true end)
  dash.key("s", "solve", function() done = true end)
  log.info("move the board in front of the camera; k captures a view, s solves")
  while not done do
    if wanted then
      wanted = false
      local ok, n = calib.checkerboard(pattern)
      if ok then log.info("view " .. n .. " captured") else log.warn(n) end
    end
    time.sleep(0.1)
  end
  return calib.views(), calib.views()
end

local names = { "fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3" }
local results = {}
for run = 1, runs do
  calib.views(true)
  local got, tried
  if in_sim then got, tried = capture_sim() else got, tried = capture_by_hand() end
  log.info(string.format("run %d: the %d×%d board was found in %d of %d views", run, pattern.cols, pattern.rows, got, tried))
  local fit, err = calib.intrinsics({ drop_above_px = drop })
  if not fit and err.fit then
    log.warn(err) -- fitted, not saved (a full disk)
    fit = err.fit
  elseif not fit then
    error("intrinsic calibration failed: " .. err, 0)
  end
  log.info(string.format("run %d: fx %.2f fy %.2f cx %.2f cy %.2f px, rms %.3f px over %d views%s", run,
    fit.fx, fit.fy, fit.cx, fit.cy, fit.rms_px, fit.views - #fit.dropped,
    #fit.dropped > 0 and (" (" .. #fit.dropped .. " dropped)") or ""))
  if #fit.dropped > 0 then
    local why = {}
    for _, i in ipairs(fit.dropped) do why[#why + 1] = string.format("%d (%.2f px)", i, fit.per_view_px[i]) end
    log.info(string.format("  left out as outliers, their error above %.3f px: views %s", fit.drop_limit_px,
      table.concat(why, ", ")))
  end
  for _, c in ipairs(fit.compare) do
    log.info(string.format("  %-3s fit %12.6f  camera %12.6f  diff %+10.6f%s", c.name, c.fit, c.camera, c.diff,
      c.percent and string.format("  (%+.3f %%)", c.percent) or ""))
  end
  log.info(string.format("  the fitted distortion is within %.3f px of the camera's over the image", fit.distortion_diff_px))
  results[#results + 1] = fit
  data.save("intrinsics_run" .. run .. ".json", fit)
end
if runs > 1 then
  for i, name in ipairs(names) do
    local vals = {}
    for _, f in ipairs(results) do
      vals[#vals + 1] = (i <= 4) and f[name] or f.dist[i - 4]
    end
    local mean = 0
    for _, v in ipairs(vals) do mean = mean + v end
    mean = mean / #vals
    local var = 0
    for _, v in ipairs(vals) do var = var + (v - mean) ^ 2 end
    log.info(string.format("%-3s mean %12.6f  std %.6f over %d runs", name, mean, math.sqrt(var / (#vals - 1)), #vals))
  end
end
if in_sim then world.drop_checkerboard() end
