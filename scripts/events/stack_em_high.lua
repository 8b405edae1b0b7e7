-- "Stack 'em high" (competition E4, 2024-02): a stack per size in rainbow order, red lowest.
-- Level 1: six large blocks; level 2: a large and a small stack; level 3: the arch pieces go
-- between the small blocks (red, orange, arch, yellow, green, arch, blue, purple). The blocks
-- start in the positive half plane (up to 2 high from level 2); the stacks go up in the negative
-- one. Vision only.
local motion = require("motion")
local board = require("board")
local ctx = ...
local level = tonumber((ctx and ctx.args and ctx.args.level) or "1")
motion.speed = 1.5
motion.line_speed = 150
board.calibrate()

local LARGE, SMALL = board.side("large"), board.side("small")
-- An arch piece is as high as a large cube (the distractors are cut to the large blocks).
local ARCH = LARGE
local sizes = level == 1 and { "large" } or { "large", "small" }
-- The height of the surface the last piece of each stack goes on.
local last = { large = 5 * LARGE, small = level == 3 and 5 * SMALL + 2 * ARCH or 5 * SMALL }
local spots = {
  large = board.reachable_spot({ 160, 190, 130, 220 }, { -140, -110, -170 }, last.large, LARGE),
}
if level > 1 then
  spots.small = board.reachable_spot({ 260, 230, 290 }, { -160, -130, -190, -220 }, last.small, SMALL)
end
for size, s in pairs(spots) do
  if not s then error("no reachable spot for the " .. size .. " stack", 0) end
  log.info(string.format("the %s stack goes up at (%d, %d)", size, s[1], s[2]))
end

-- Starting stacks come apart first (every colour must be seen before red goes down), onto free
-- cells away from the stacks.
local avoid = {}
for _, s in pairs(spots) do avoid[#avoid + 1] = s end
board.unstack(board.cells(60, avoid, 110))

local function on_a_stack(b)
  for _, s in pairs(spots) do
    if math.sqrt((b.x - s[1]) ^ 2 + (b.y - s[2]) ^ 2) < 30 then return true end
  end
  return false
end

-- The arch pieces, seen as distractors longer than a block.
local function an_arch()
  local _, all = board.look()
  for _, d in ipairs(all) do
    if d.distractor and d.length and d.length > 60 and not on_a_stack(d) then return d end
  end
end

for _, size in ipairs(sizes) do
  local blocks = board.look()
  local mine = {}
  for _, b in ipairs(blocks) do
    if b.size == size and not on_a_stack(b) then mine[#mine + 1] = b end
  end
  local spot, height = spots[size], 0
  local order = board.by_rainbow(mine)
  local names = {}
  for i, b in ipairs(order) do names[i] = string.format("%s (%.0f, %.0f)", b.colour, b.x, b.y) end
  log.info(string.format("the %s blocks in rainbow order: %s", size, table.concat(names, ", ")))
  for k, want in ipairs(order) do
    local b
    for _, c in ipairs(board.look()) do
      if c.size == size and c.colour == want.colour and not on_a_stack(c) then b = c break end
    end
    if not b then error("the " .. want.colour .. " " .. size .. " block is gone from view", 0) end
    board.move(b, spot[1], spot[2], height)
    height = height + board.side(size)
    if level == 3 and size == "small" and (k == 2 or k == 4) then
      local a = an_arch()
      if not a then error("no arch piece in view for the small stack", 0) end
      -- Taken across its width: the jaws close across the long axis's normal.
      local piece = { x = a.x, y = a.y, z = a.z, yaw = a.long_yaw, side_mm = ARCH, exact = true,
        colour = a.colour, size = "arch" }
      board.move(piece, spot[1], spot[2], height)
      height = height + ARCH
    end
  end
  log.info(string.format("the %s stack is %d mm high", size, height))
end
-- Parked out of the camera's way: the judge (and `armlab event`) looks at the board.
assert(motion.clear_view())
log.info("stacked")
