-- Joint moves back and forth on the RX200 (tests/station/rx200.rs drives it on the fake servo bus):
-- `--arg rounds=N` times through three waypoints, logging each arrival.
local ctx = ...
local rounds = tonumber((ctx and ctx.args and ctx.args.rounds) or "1")
local waypoints = { { 0.5, 0.2, 0.3, 0.5, 0 }, { -0.5, 0.1, 0.2, 0.6, 0.5 }, { 0, 0, 0, 0, 0 } }
for r = 1, rounds do
  for i, q in ipairs(waypoints) do
    assert(arm.move_j(q, { speed = 1.0 }))
    local now = arm.joints()
    local worst = 0
    for j = 1, #q do worst = math.max(worst, math.abs(now[j] - q[j])) end
    log.info(string.format("round %d waypoint %d reached, %.4f rad worst", r, i, worst))
  end
end
assert(arm.gripper("close"))
log.info("gripper " .. arm.state().gripper)
