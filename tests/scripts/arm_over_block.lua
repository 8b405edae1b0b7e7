-- The arm hovers over a block: vision must say the block is behind the arm (occluded, or the
-- point hidden), never report it missing or somewhere else; with the arm clear it is found.
local motion = require("motion")
assert(motion.clear_view())
assert(calib.from_tags())
calib.fit_depth()

-- What became of each true block in one look: found (within 3 mm), occluded, hidden, or wrong.
local function judge(label)
  local seen = assert(vision.blocks({ all = true }))
  for _, p in ipairs(world.blocks()) do
    local top = p.base_z + p.side_mm
    local verdict = "missing"
    for _, b in ipairs(seen) do
      if b.colour == p.colour then
        local d = math.sqrt((b.x - p.x) ^ 2 + (b.y - p.y) ^ 2)
        if b.occluded and d < 60 then
          verdict = "occluded"
        elseif not b.occluded and d < 3 then
          verdict = "found"
        elseif not b.occluded and verdict == "missing" then
          verdict = string.format("misplaced by %.1f mm", d)
        end
      end
    end
    if verdict == "missing" and vision.hidden(p.x, p.y, top) then verdict = "hidden" end
    print(string.format("%s: %s %s at (%.0f, %.0f): %s", label, p.colour, p.size, p.x, p.y, verdict))
  end
end

judge("clear")
-- Over the green block, 70 mm above its top, the jaws open.
local green
for _, p in ipairs(world.blocks()) do
  if p.colour == "green" then green = p end
end
assert(arm.move_to({ x = green.x + 12, y = green.y, z = green.base_z + green.side_mm + 70,
  roll = math.pi, pitch = 0, yaw = 0 }))
judge("over")
assert(motion.clear_view())
judge("again")
