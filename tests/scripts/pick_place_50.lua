-- 50 pick-and-place moves between random free cells, found by vision, checked by ground truth.
local motion = require("motion")
assert(motion.clear_view())
assert(calib.from_tags())
assert(calib.fit_depth())
local seed = 12345
local function rand(n) seed = (seed * 1103515245 + 12345) % 2147483648; return seed % n + 1 end
local cells = {}
for x = 125, 375, 50 do
  for y = -275, 275, 50 do
    local r = math.sqrt(x * x + y * y)
    local near_tag = (math.abs(x - 100) < 60 or math.abs(x - 400) < 60) and math.abs(math.abs(y) - 300) < 60
    if r >= 170 and r <= 360 and not near_tag then cells[#cells + 1] = { x, y } end
  end
end
local moves = 0
for i = 1, 50 do
  -- The arm is in the picture: out of the camera's way before each look.
  assert(motion.clear_view())
  local blocks = assert(vision.blocks())
  assert(#blocks == 4, "four blocks seen, got " .. #blocks)
  local b = blocks[rand(#blocks)]
  local target
  repeat target = cells[rand(#cells)] until motion.cell_free(target, blocks, 80, b)
  assert(motion.pick(b))
  assert(motion.place(target[1], target[2], 0))
  -- Ground truth: a block of that colour now stands on the target cell.
  local landed = false
  for _, p in ipairs(world.blocks()) do
    if p.colour == b.colour and p.size == b.size
      and math.abs(p.x - target[1]) < 3 and math.abs(p.y - target[2]) < 3 and p.base_z == 0 then
      landed = true
    end
  end
  assert(landed, string.format("move %d: the %s %s block is not on (%d, %d)", i, b.colour, b.size, target[1], target[2]))
  assert(world.collisions() == 0, "move " .. i .. ": a collision")
  moves = moves + 1
end
log.info("pick-and-place moves done: " .. moves .. ", collisions: " .. world.collisions())
