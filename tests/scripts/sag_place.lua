-- Pick-and-place with the sagging arm (issue 17): a large block picked at a fixed spot and set
-- down at targets over the reachable board, once aimed by FK alone (motion.compensate = false)
-- and once with the station's fitted sag model. For each way: where the tool really was when
-- the jaws opened (world.tool()) against where it was sent, where the block ended
-- (world.blocks()) against where it was meant to go, and the collisions. Prints PLACE lines.
local motion = require("motion")
local side = config.workcell.cubes.large
local PICK = { x = 250, y = 0 }

-- Where the tool is when the jaws open (motion.place opens them down at the release point).
local released
local open = arm.open_gripper
arm.open_gripper = function(...)
  released = world.tool()
  return open(...)
end

local report = {}
for _, way in ipairs({ "nominal", "aimed" }) do
  motion.compensate = (way == "aimed")
  local tool_sum, tool_max, block_sum, block_max, n = 0, 0, 0, 0, 0
  local collisions = 0
  for _, x in ipairs({ 160, 260, 360 }) do
    for _, y in ipairs({ -220, -90, 110, 240 }) do
      time.sleep(0)
      world.clear()
      assert(world.spawn({ colour = "red", size = "large", x = PICK.x, y = PICK.y, z = 0 }))
      local block = { x = PICK.x, y = PICK.y, z = side, yaw = 0, size = "large" }
      assert(motion.pick_and_place(block, x, y, 0, 0))
      local to = { x, y, side / 2 + motion.clearance }
      local te = math.sqrt((released.x - to[1]) ^ 2 + (released.y - to[2]) ^ 2 + (released.z - to[3]) ^ 2)
      collisions = collisions + world.collisions() -- world.clear() starts the count again
      local b = world.blocks()[1]
      local be = math.sqrt((b.x - x) ^ 2 + (b.y - y) ^ 2)
      tool_sum, tool_max = tool_sum + te, math.max(tool_max, te)
      block_sum, block_max = block_sum + be, math.max(block_max, be)
      n = n + 1
    end
  end
  report[#report + 1] = string.format(
    "PLACE %s tool_mean=%.3f tool_max=%.3f block_mean=%.3f block_max=%.3f collisions=%d n=%d",
    way, tool_sum / n, tool_max, block_sum / n, block_max, collisions, n)
end
for _, line in ipairs(report) do print(line) end
