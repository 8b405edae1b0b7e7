-- Teach and repeat (Checkpoint 1, Task 1.4).
--
--   armlab run scripts/tasks/teach_repeat.lua --arg mode=record --arg name=demo --arg hand=hand
--   armlab run scripts/tasks/teach_repeat.lua --arg mode=replay --arg name=demo --arg cycles=5
--
-- record: turns on teach (free-drive) mode and records waypoints. In the dashboard, move the arm
--   (by hand on the real arm; with ↑↓ to pick a joint and ←→ to move it in the simulator), press g
--   to toggle the gripper state to record, w to record a waypoint, x to replay what was taught
--   (saved first; teach mode again after) and s to save and finish. Headless, `hand` names a data
--   file with the positions and gripper states a hand would produce
--   ({ {q = {...}, gripper = "closed"}, ... }).
-- replay: loads `name` and replays it `cycles` times at `speed` rad/s with `pause` s between
--   waypoints; moves first, then actuates the gripper.
local teach = require("teach")

local M = {}

local function number_arg(ctx, key, default)
  local v = ctx.args[key]
  if v == nil then return default end
  local n = tonumber(v)
  if not n then error(string.format("--arg %s=%s: expected a number", key, v), 0) end
  return n
end

-- Saves the waypoints taught so far and replays them once, then teach mode again: the student
-- sees what was taught without leaving the task.
local function replay_taught(name, waypoints)
  if #waypoints == 0 then
    log.warn("nothing to replay yet: w records a waypoint")
    return
  end
  local ok, werr = teach.save(name, waypoints)
  if not ok then error(werr, 0) end
  arm.teach(false)
  log.info(string.format("replaying the %d waypoints taught (saved as %s)", #waypoints, name))
  local done, err = teach.replay(waypoints, { pause = 0.5 })
  if not done then log.warn("replay stopped: " .. err) end
  arm.teach(true)
  log.info("teach mode again: w records more, x replays, s saves and finishes")
end

-- Records from the dashboard keys until s is pressed; x replays what was taught so far.
local function record_interactively(name)
  local waypoints, done, gripper, replay = {}, false, "open", false
  dash.key("g", "gripper state to record (open/closed)", function()
    gripper = (gripper == "open") and "closed" or "open"
    dash.set("gripper to record", gripper)
  end)
  dash.key("w", "waypoint: record the arm as it is", function()
    local wp = teach.capture()
    wp.gripper = gripper
    waypoints[#waypoints + 1] = wp
    dash.set("waypoints", #waypoints)
    log.info(string.format("recorded waypoint %d (gripper %s)", #waypoints, gripper))
  end)
  dash.key("x", "replay what was taught (saves it first)", function() replay = true end)
  dash.key("s", "save and finish", function() done = true end)
  dash.set("waypoints", 0)
  dash.set("gripper to record", gripper)
  log.info("teach mode: move the arm (simulator: ↑↓ choose a joint, ←→ move it; a real arm: "
    .. "by hand), g gripper state, w record a waypoint, x replay, s save and finish, q quit")
  while not done do
    if replay then
      replay = false
      replay_taught(name, waypoints)
    end
    time.sleep(0.05)
  end
  return waypoints
end

function M.record(ctx)
  local name = ctx.args.name or "teach"
  arm.teach(true)
  if not ctx.args.hand then
    local waypoints = record_interactively(name)
    arm.teach(false)
    local ok, werr = teach.save(name, waypoints)
    if not ok then error(werr, 0) end
    log.info(string.format("saved %d waypoints as %s", #waypoints, name))
    return
  end
  local hand, err = data.load(ctx.args.hand)
  if not hand then
    error("record mode: cannot read the hand's positions (--arg hand=NAME): " .. err, 0)
  end
  local waypoints = {}
  for i, pos in ipairs(hand) do
    arm.set_joints(pos.q)               -- the hand moves the arm
    if pos.gripper == "closed" then arm.close_gripper() else arm.open_gripper() end
    waypoints[#waypoints + 1] = teach.capture()
    log.info(string.format("recorded waypoint %d (gripper %s)", i, waypoints[#waypoints].gripper))
  end
  arm.teach(false)
  local ok, werr = teach.save(name, waypoints)
  if not ok then error(werr, 0) end
  log.info(string.format("saved %d waypoints as %s", #waypoints, name))
end

function M.replay(ctx)
  local name = ctx.args.name or "teach"
  local waypoints, err = teach.load(name)
  if not waypoints then error(err, 0) end
  local cycles = number_arg(ctx, "cycles", 1)
  local ok, trace = teach.replay(waypoints, {
    cycles = cycles,
    speed = number_arg(ctx, "speed", nil),
    pause = number_arg(ctx, "pause", 0.5),
  })
  if not ok then error(trace, 0) end
  local report = { cycles = cycles, final = arm.joints(), gripper = arm.state().gripper, t = time.now(), trace = trace }
  data.save(name .. "_replay", report)
  log.info(string.format("replayed %s %d times in %.1f s", name, cycles, time.now()))
end

function M.run(ctx)
  local mode = ctx.args.mode or "replay"
  if mode == "record" then return M.record(ctx) end
  if mode == "replay" then return M.replay(ctx) end
  error("--arg mode=" .. mode .. ": use record or replay", 0)
end

return M
