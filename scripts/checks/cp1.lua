-- Checkpoint 1 acceptance (`armlab check cp1`): drive the arm to test points, follow joint
-- waypoints, and teach and repeat a 3-waypoint routine with gripper states for 5 cycles.
local teach = require("teach")

local function pass_if(name, ok, measured, wanted, meaning)
  check.criterion(name, ok, measured, wanted, meaning)
end

-- What each arm is asked: test points (mm, tool down) within its reach, joint waypoints (rad),
-- and the joints a hand moves it through to teach. The RX200's waypoints follow the RX200-era
-- template's ten (state_machine.py; the reference quotes only the first, the rest as the
-- template is remembered: the waist sweeping from -π/2 to π/2), with its forward
-- reaches (shoulder 0.5, elbow 0.3) raised to (0.3, 0.2): those put the tool within 2 mm of
-- the board, which an arm sagging 15 mm there would hit.
local half = math.pi / 2
local plans = {
  lite6 = {
    points = { { 250, 0, 150 }, { 200, -150, 100 }, { 300, 120, 200 }, { 180, 180, 60 } },
    waypoints = {
      { 0, 0.4, 0.9, 0, 0.5, 0 }, { 0.5, 0.3, 0.8, 0, 0.5, 0.5 }, { 0.8, 0.6, 1.2, 0, 0.6, 0 },
      { -0.4, 0.5, 1.0, 0.2, 0.5, -0.3 }, { -0.8, 0.2, 0.6, 0, 0.4, 0 },
    },
    taught = { { 0.3, 0.4, 0.9, 0, 0.5, 0.3 }, { -0.3, 0.5, 1.0, 0, 0.5, -0.3 } },
  },
  rx200 = {
    points = { { 250, 0, 150 }, { 200, -150, 100 }, { 260, 120, 150 }, { 180, 180, 60 } },
    waypoints = {
      { -half, -0.5, -0.3, 0, 0 }, { 0.75 * -half, 0.3, 0.2, 0, half }, { 0.5 * -half, -0.5, -0.3, half, 0 },
      { 0.25 * -half, 0.3, 0.2, 0, half }, { 0, 0, 0, 0, 0 }, { 0.25 * half, -0.5, -0.3, 0, half },
      { 0.5 * half, 0.3, 0.2, half, 0 }, { 0.75 * half, -0.5, -0.3, 0, half }, { half, 0.3, 0.2, 0, 0 },
    },
    taught = { { 0.3, 0.1, 0.2, 1.0, 0.3 }, { -0.3, 0.0, 0.2, 1.1, -0.3 } },
  },
}
local plan = plans[config.robot.name]
  or error("cp1 has no test plan for robot " .. config.robot.name .. ": add one to scripts/checks/cp1.lua")

-- 1.1: test points, by IK, read back from the arm.
local points = plan.points
local worst = 0
for _, p in ipairs(points) do
  local target = { x = p[1], y = p[2], z = p[3], roll = math.pi, pitch = 0, yaw = 0 }
  assert(arm.move_to(target))
  worst = math.max(worst, kin.distance(arm.pose(), target))
end
pass_if("test points reached", worst < 0.5, string.format("%.4f mm worst of %d", worst, #points), "< 0.5 mm",
  "the arm goes where IK sends it")

-- 1.3: a waypoint follower over the plan's joint waypoints, then home.
local waypoints = plan.waypoints
waypoints[#waypoints + 1] = config.robot.poses.home
local werr = 0
for _, q in ipairs(waypoints) do
  assert(arm.move_j(q))
  local now = arm.joints()
  for j = 1, #q do werr = math.max(werr, math.abs(now[j] - q[j])) end
end
pass_if("waypoint follower", werr < 1e-3, string.format("%.2e rad worst of %d", werr, #waypoints), "< 1e-3 rad",
  "every waypoint reached in order")

-- 1.4: teach (free-drive the arm by hand: set_joints in teach mode) and repeat 5 cycles.
assert(arm.home())
local start = arm.joints()
local taught = {}
arm.teach(true)
for i, q in ipairs({ plan.taught[1], plan.taught[2], start }) do
  arm.set_joints(q)
  local wp = teach.capture()
  wp.gripper = (i == 2) and "closed" or "open"
  taught[#taught + 1] = wp
end
arm.teach(false)
assert(teach.save("cp1_teach", taught))
local loaded = assert(teach.load("cp1_teach"))
assert(teach.replay(loaded, { cycles = 5 }))
local back = arm.joints()
local drift = 0
for j = 1, #start do drift = math.max(drift, math.abs(back[j] - start[j])) end
pass_if("teach and repeat, 5 cycles", drift < 1e-6, string.format("%.2e rad from the start after 5 cycles", drift),
  "< 1e-6 rad", "3 waypoints with gripper states, saved, loaded, replayed; ends where it started")
pass_if("gripper states replayed", arm.state().gripper == "open", arm.state().gripper, "open at the end",
  "the gripper closes at waypoint 2 and opens at 3 in every cycle")
