-- "Sort 'n stack" (competition E1, 2024-10/2025). The blocks start in the positive half plane.
-- Level 1: put the three large blocks in the negative half plane (y < 0). Levels 2–3: small
-- blocks to the arm's side of x = 250 mm, large ones beyond it, both in y < 0 and each size in
-- one stack in rainbow order (red lowest); level 3 starts stacked 2 high, with distractors that
-- stay where they are. Vision only.
local motion = require("motion")
local board = require("board")
local ctx = ...
local level = tonumber((ctx and ctx.args and ctx.args.level) or "1")
-- The clock runs: joint moves at 1.5 rad/s, straight moves at 150 mm/s.
motion.speed = 1.5
motion.line_speed = 150
board.calibrate()

if level == 1 then
  local cells = {}
  for _, y in ipairs({ -140, -220, -300 }) do
    for _, x in ipairs({ 180, 260, 340 }) do
      if motion.reachable(x, y, board.side("large") / 2) then cells[#cells + 1] = { x, y } end
    end
  end
  for _ = 1, 10 do
    local blocks, all = board.look()
    local todo
    for _, b in ipairs(blocks) do
      if b.y > -40 and b.grabbable then todo = b break end
    end
    if not todo then break end
    local cell = board.free_cell(cells, all, 75)
    if not cell then error("no free cell in the negative half plane", 0) end
    board.move(todo, cell[1], cell[2], 0)
  end
else
  -- The two stacks: 3 high, reachable for the top block.
  local ys = { -180, -220, -140, -260 }
  local spots = {
    small = board.reachable_spot({ 190, 160, 220, 130 }, ys, 2 * board.side("small"), board.side("small")),
    large = board.reachable_spot({ 320, 290, 350, 270 }, ys, 2 * board.side("large"), board.side("large")),
  }
  for size, s in pairs(spots) do
    if not s then error("no reachable spot for the " .. size .. " stack", 0) end
  end
  -- Stacked blocks first come down onto free cells of the positive half, so every colour is
  -- known before the stacks go up in order.
  local staging = {}
  for _, c in ipairs(board.cells(60, { spots.small, spots.large }, 100)) do
    if c[2] > 40 then staging[#staging + 1] = c end
  end
  board.unstack(staging)
  local blocks = board.look()
  for _, size in ipairs({ "small", "large" }) do
    local mine = {}
    for _, b in ipairs(blocks) do
      if b.size == size then mine[#mine + 1] = b end
    end
    local height, spot = 0, spots[size]
    for _, want in ipairs(board.by_rainbow(mine)) do
      -- Look again: the block may have been seen before a neighbour moved.
      local now = board.look()
      local b
      for _, c in ipairs(now) do
        if c.size == size and c.colour == want.colour and c.y > 0 then b = c break end
      end
      if not b then error("the " .. want.colour .. " " .. size .. " block is gone from view", 0) end
      board.move(b, spot[1], spot[2], height)
      height = height + board.side(size)
    end
  end
end
-- Parked out of the camera's way: the judge (and `armlab event`) looks at the board.
assert(motion.clear_view())
log.info("sorted")
