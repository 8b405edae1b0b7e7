-- "Line 'em up" (competition E2, 2024-10/2025): a line per size in rainbow order, centres on a
-- straight line, each line shorter than 30 cm. Level 1: six large blocks; level 2: six large
-- and six small, starting stacked up to 2 high; level 3: up to 3 high, with distractors that
-- stay where they are. Vision only.
--
-- Each size has one block of each rainbow colour, so a block's colour says its slot: the lines
-- are laid out first and every block goes straight to its slot (stacks need not come apart
-- first). The lines run along x in the negative half plane; the jaws close across the line, so
-- the open fingers never reach a neighbour.
local motion = require("motion")
local board = require("board")
local ctx = ...
local level = tonumber((ctx and ctx.args and ctx.args.level) or "1")
motion.speed = 1.5
motion.line_speed = 150
board.calibrate()

-- A line of six slots `gap` apart at the first y of `ys` where every slot is reachable,
-- starting 140–200 mm out, or nearer the base for an arm with a shorter reach (the RX200).
local function lay_out(side, gap, ys)
  local starts = {}
  for x0 = 140, 200, 10 do starts[#starts + 1] = x0 end
  for x0 = 130, 40, -10 do starts[#starts + 1] = x0 end
  for _, y in ipairs(ys) do
    for _, x0 in ipairs(starts) do
      local ok = true
      for k = 0, 5 do
        if not motion.reachable(x0 + gap * k, y, side / 2 + motion.clearance) then ok = false break end
      end
      if ok then return { x0 = x0, y = y, gap = gap } end
    end
  end
end
-- Slots a side and 7 mm (large) or 10 mm (small) apart: room for the jaws between neighbours.
local LARGE, SMALL = board.side("large"), board.side("small")
local lines = { large = lay_out(LARGE, LARGE + 7, { -150, -130, -170 }) }
local sizes = { "large" }
if level > 1 then
  lines.small = lay_out(SMALL, SMALL + 10, { -240, -260, -220 })
  sizes[2] = "small"
end
for _, size in ipairs(sizes) do
  local l = lines[size]
  if not l then error("no reachable place for the " .. size .. " line: six slots in a row the arm reaches top-down", 0) end
  log.info(string.format("the %s line: %d slots from (%d, %d), %d mm apart", size, 6, l.x0, l.y, l.gap))
end

local moved = 0
for _ = 1, 40 do
  local blocks = board.look()
  -- The next block: not yet in a line (those are at y < -60), grabbable, highest first.
  local todo
  for _, b in ipairs(blocks) do
    if b.y > -60 and b.grabbable and lines[b.size] and (not todo or b.z > todo.z) then todo = b end
  end
  if not todo then break end
  local l = lines[todo.size]
  local slot = board.rank(todo.colour)
  if slot > 6 then error("a block of unknown colour at (" .. todo.x .. ", " .. todo.y .. ")", 0) end
  -- yaw 0 (exact): the jaws close along y, across the line.
  board.move(todo, l.x0 + l.gap * (slot - 1), l.y, 0, 0, true)
  moved = moved + 1
end
-- Parked out of the camera's way: the judge (and `armlab event`) looks at the board.
assert(motion.clear_view())
log.info(string.format("lined up %d blocks", moved))
