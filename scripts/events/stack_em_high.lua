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
-- Each stack's pieces from the bottom: six blocks, and at level 3 an arch after the small
-- stack's second and fourth.
local pieces = { large = { LARGE, LARGE, LARGE, LARGE, LARGE, LARGE } }
if level > 1 then
  pieces.small = level == 3 and { SMALL, SMALL, ARCH, SMALL, SMALL, ARCH, SMALL, SMALL }
    or { SMALL, SMALL, SMALL, SMALL, SMALL, SMALL }
end
local candidates = {
  large = { { 160, 190, 130, 220 }, { -140, -110, -170 } },
  small = { { 260, 230, 290 }, { -160, -130, -190, -220 } },
}
-- The tallest stack the arm can finish at one of the spots: the whole level's where it
-- reaches, else as many pieces as it can set down (and the log says why it stops short: a
-- 5-joint arm like the RX200 cannot hold a block top-down high above a spot near its base).
local spots, caps = {}, {}
for size, list in pairs(pieces) do
  local surface = {}
  local z = 0
  for i, h in ipairs(list) do
    surface[i] = z
    z = z + h
  end
  for k = #list, 1, -1 do
    local s = board.reachable_spot(candidates[size][1], candidates[size][2], surface[k], list[k])
    if s then
      spots[size], caps[size] = s, k
      break
    end
  end
  if not spots[size] then error("no spot where the arm can set a " .. size .. " block down on the board", 0) end
  if caps[size] < #list then
    log.warn(string.format(
      "the %s stack stops at %d of %d pieces: the arm cannot set piece %d down top-down at z %.0f mm at any of the spots (out of its reach with the gripper pointing down)",
      size, caps[size], #list, caps[size] + 1, surface[caps[size] + 1] + list[caps[size] + 1] / 2))
  end
  log.info(string.format("the %s stack goes up at (%d, %d)", size, spots[size][1], spots[size][2]))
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
  local spot, height, placed = spots[size], 0, 0
  local order = board.by_rainbow(mine)
  local names = {}
  for i, b in ipairs(order) do names[i] = string.format("%s (%.0f, %.0f)", b.colour, b.x, b.y) end
  log.info(string.format("the %s blocks in rainbow order: %s", size, table.concat(names, ", ")))
  for k, want in ipairs(order) do
    if placed >= caps[size] then break end
    local b
    for _, c in ipairs(board.look()) do
      if c.size == size and c.colour == want.colour and not on_a_stack(c) then b = c break end
    end
    if not b then error("the " .. want.colour .. " " .. size .. " block is gone from view", 0) end
    board.move(b, spot[1], spot[2], height)
    height = height + board.side(size)
    placed = placed + 1
    if level == 3 and size == "small" and (k == 2 or k == 4) and placed < caps[size] then
      local a = an_arch()
      if not a then error("no arch piece in view for the small stack", 0) end
      -- Taken across its width: the jaws close across the long axis's normal.
      local piece = { x = a.x, y = a.y, z = a.z, yaw = a.long_yaw, side_mm = ARCH, exact = true,
        colour = a.colour, size = "arch" }
      board.move(piece, spot[1], spot[2], height)
      height = height + ARCH
      placed = placed + 1
    end
  end
  log.info(string.format("the %s stack is %d mm high", size, height))
end
-- Parked out of the camera's way: the judge (and `armlab event`) looks at the board.
assert(motion.clear_view())
log.info("stacked")
