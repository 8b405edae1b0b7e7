-- Five large blocks, each found by vision, stacked in one place.
local motion = require("motion")
assert(motion.clear_view())
assert(calib.from_tags())
assert(calib.fit_depth())
local spot = { 250, 0 }
for k = 0, 4 do
  -- The arm is in the picture: out of the camera's way before each look.
  assert(motion.clear_view())
  local blocks = assert(vision.blocks())
  local pick
  for _, b in ipairs(blocks) do
    if b.grabbable and math.sqrt((b.x - spot[1]) ^ 2 + (b.y - spot[2]) ^ 2) > 30 then pick = b break end
  end
  assert(pick, "a block to stack")
  assert(motion.pick(pick))
  assert(motion.place(spot[1], spot[2], 38 * k, 0))
end
local tops = {}
for _, p in ipairs(world.blocks()) do tops[#tops + 1] = p.z end
table.sort(tops)
log.info("tops: " .. table.concat(tops, " "))
assert(world.collisions() == 0, "a collision")
