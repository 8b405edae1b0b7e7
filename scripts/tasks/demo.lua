-- The whole pipeline (`armlab demo`, about 160 s of station time): calibrate the camera from the board's
-- AprilTags, find the blocks, sort them by size into the two halves of the board (large to
-- y < 0, small to y > 0), and report what the camera sees at the end.
local motion = require("motion")

assert(motion.clear_view())
local ok, message = calib.from_tags()
if not ok then error("calibration failed: " .. message, 0) end
log.info(message)
local fitted, report = calib.fit_depth()
log.info(fitted and report or ("no depth correction: " .. report))

-- Where each size goes: cells in rows on its half, nearest the base first, within reach.
local function targets(sign)
  local list = {}
  for _, y in ipairs({ 130, 210, 290 }) do
    for _, x in ipairs({ 160, 240, 320 }) do
      if motion.reachable(x, sign * y, config.workcell.cubes.large / 2) then list[#list + 1] = { x, sign * y } end
    end
  end
  return list
end
local homes = { large = targets(-1), small = targets(1) }
local function on_its_side(b) return (b.y < -60 and b.size == "large") or (b.y > 60 and b.size == "small") end


local moves = 0
for _ = 1, 20 do
  assert(motion.clear_view())
  local all = assert(vision.blocks({ all = true }))
  local blocks, todo = {}, nil
  for _, b in ipairs(all) do
    if not b.distractor then blocks[#blocks + 1] = b end
  end
  -- First whatever stands on another block, then whatever is on the wrong half.
  for _, b in ipairs(blocks) do
    if b.grabbable and b.level > 0 then todo = b break end
  end
  if not todo then
    for _, b in ipairs(blocks) do
      if b.grabbable and not on_its_side(b) then todo = b break end
    end
  end
  if not todo then break end
  local cell
  for _, c in ipairs(homes[todo.size]) do
    if motion.cell_free(c, blocks, 70) then cell = c break end
  end
  if not cell then error("no free cell left for the " .. todo.size .. " blocks", 0) end
  log.info(string.format("moving the %s %s block from (%.0f, %.0f) to (%.0f, %.0f)",
    todo.colour, todo.size, todo.x, todo.y, cell[1], cell[2]))
  local done, why = motion.pick_and_place(todo, cell[1], cell[2], 0)
  if not done then error(why, 0) end
  moves = moves + 1
end
motion.home()

-- The result, as the camera sees it.
local large, small, wrong = 0, 0, 0
assert(motion.clear_view())
for _, b in ipairs(assert(vision.blocks())) do
  if b.size == "large" then large = large + 1 else small = small + 1 end
  if not on_its_side(b) or b.level > 0 then wrong = wrong + 1 end
end
log.info(string.format("sorted with %d moves: %d large blocks at y < 0, %d small at y > 0, %d out of place",
  moves, large, small, wrong))
if wrong > 0 then error(wrong .. " block(s) are not where they belong", 0) end
