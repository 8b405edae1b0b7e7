-- The waypoint follower (Checkpoint 1, Task 1.3): follow a list of joint waypoints.
--
--   armlab run scripts/tasks/waypoints.lua --arg file=my_waypoints --arg cycles=1
--
-- `file` names a data file holding { {q1..qn}, ... } in rad (6 to 10 waypoints, as the lab
-- asks); without it the built-in routine below runs. Degrees are for people: `deg=true` reads
-- the file in degrees.
local M = {}

-- Routines of 8 waypoints over the front of the board (deg), one per robot: the Lite 6's six
-- joints, the RX200's five (waist, shoulder, elbow, wrist angle, wrist rotate).
local DEMO_DEG = {
  lite6 = {
    { 0, 9.9, 31.8, 0, 21.9, 0 },
    { 30, 20, 50, 0, 30, 30 },
    { 45, 35, 70, 0, 35, 0 },
    { 20, 15, 40, 10, 25, -20 },
    { -20, 15, 40, -10, 25, 20 },
    { -45, 35, 70, 0, 35, 0 },
    { -30, 20, 50, 0, 30, -30 },
    { 0, 9.9, 31.8, 0, 21.9, 0 },
  },
  rx200 = {
    { 0, -10, 10, 30, 0 },
    { 30, 0, 10, 30, 30 },
    { 45, 5, 5, 30, 0 },
    { 20, 0, 5, 20, -20 },
    { -20, 0, 5, 20, 20 },
    { -45, 5, 5, 30, 0 },
    { -30, 0, 10, 30, -30 },
    { 0, -10, 10, 30, 0 },
  },
}

local function to_rad(list)
  local out = {}
  for i, q in ipairs(list) do
    out[i] = {}
    for j, v in ipairs(q) do out[i][j] = math.rad(v) end
  end
  return out
end

function M.run(ctx)
  local list
  if ctx.args.file then
    local t, err = data.load(ctx.args.file)
    if not t then error(err, 0) end
    list = (ctx.args.deg == "true") and to_rad(t) or t
  else
    local robot = config.robot.name
    local routine = DEMO_DEG[robot]
    if not routine then
      error(string.format("no built-in routine for the %s: give your waypoints with --arg file=NAME", robot), 0)
    end
    list = to_rad(routine)
  end
  local n = #config.robot.joints
  for i, q in ipairs(list) do
    if #q ~= n then
      error(string.format("waypoint %d has %d joints; the %s has %d (%s)", i, #q, config.robot.name, n,
        table.concat(config.robot.joints, ", ")), 0)
    end
  end
  if #list < 6 or #list > 10 then
    log.warn(string.format("%d waypoints: the checkpoint asks for 6 to 10", #list))
  end
  local cycles = tonumber(ctx.args.cycles or "1") or 1
  local speed = tonumber(ctx.args.speed or "")
  for c = 1, cycles do
    for i, q in ipairs(list) do
      local ok, err = arm.move_j(q, { speed = speed })
      if not ok then error(string.format("waypoint %d: %s", i, err), 0) end
      local p = arm.pose()
      log.info(string.format("waypoint %d: tool at (%.1f, %.1f, %.1f) mm", i, p.x, p.y, p.z))
    end
    log.info(string.format("cycle %d of %d done at t = %.2f s", c, cycles, time.now()))
  end
end

return M
