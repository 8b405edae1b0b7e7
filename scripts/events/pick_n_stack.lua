-- "Pick 'n stack" (competition E2, 2024-02): every block into stacks 3 high on the AprilTags.
-- Vision only. The stacks go on the tags the arm can reach; the larger blocks go lower.
local motion = require("motion")
-- The clock runs: joint moves at 1.5 rad/s (the Lite 6 allows π, the default is 0.2π) and
-- straight moves at 150 mm/s (default 50).
motion.speed = 1.5
motion.line_speed = 150
assert(motion.clear_view())
assert(calib.from_tags())
calib.fit_depth()
-- The board's tags (config.workcell.tags) that a 3-high stack's top placement can reach.
local LARGE = config.workcell.cubes.large
local tags = {}
for _, t in ipairs(config.workcell.tags) do
  if motion.reachable(t.x, t.y, 2 * LARGE + LARGE / 2 + motion.clearance) then
    tags[#tags + 1] = { x = t.x, y = t.y, height = 0, n = 0 }
  end
end
if #tags == 0 then error("no AprilTag is within reach for a 3-high stack", 0) end
local function near(b, t) return math.abs(b.x - t.x) < 20 and math.abs(b.y - t.y) < 20 end
for _ = 1, 20 do
  assert(motion.clear_view())
  local blocks = assert(vision.blocks())
  -- The next block: not already on a tag, grabbable, largest first.
  local todo
  for _, b in ipairs(blocks) do
    local placed = false
    for _, t in ipairs(tags) do if near(b, t) then placed = true end end
    if not placed and b.grabbable and (not todo or b.side_mm > todo.side_mm) then todo = b end
  end
  if not todo then break end
  local target
  for _, t in ipairs(tags) do
    if t.n < 3 then target = t break end
  end
  if not target then error("the reachable tags hold 3 each: no room for more", 0) end
  local ok, why = motion.pick_and_place(todo, target.x, target.y, target.height)
  if not ok then error(why, 0) end
  target.n = target.n + 1
  target.height = target.height + todo.side_mm
end
-- Parked out of the camera's way: the judge (and `armlab event`) looks at the board.
assert(motion.clear_view())
log.info("stacked")
