-- What the competition scripts share: the rainbow order, calibrating, seeing the board (blocks
-- and every piece, for room), free cells, reachable spots, and taking stacks apart. Vision
-- only: nothing here asks the simulator where things are.
--
--   local board = require("board")
--   board.calibrate()
--   local blocks, all = board.look()
local motion = require("motion")

local M = {}

--- The colours in rainbow order (red first), from the workcell (config.workcell.colours).
M.RAINBOW = {}
for i, c in ipairs(config.workcell.colours) do M.RAINBOW[i] = c end
local ranks = {}
for i, c in ipairs(M.RAINBOW) do ranks[c] = i end

--- A colour's place in the rainbow (1 = red; unknown colours after all).
---@param colour string
---@return integer
function M.rank(colour) return ranks[colour] or #M.RAINBOW + 1 end

--- The side of a size class ("large" or "small") in mm, from config.workcell.cubes.
---@param size string
---@return number
function M.side(size)
  local side = config.workcell.cubes[size]
  if type(side) ~= "number" then error("no cube size " .. tostring(size) .. ": large or small", 2) end
  return side
end

--- The arm out of the camera's way, then the camera pose from the tags and the depth correction;
--- an error if the tags are not seen.
function M.calibrate()
  assert(motion.clear_view())
  local ok, message = calib.from_tags()
  if not ok then error("calibration failed: " .. message, 0) end
  calib.fit_depth()
end

--- The blocks the camera sees with the arm out of its way (not distractors), and every piece
--- (distractors and covered blocks too: what takes room).
---@return Block[] blocks
---@return Block[] all
function M.look()
  assert(motion.clear_view())
  local all = assert(vision.blocks({ all = true }))
  local blocks = {}
  for _, b in ipairs(all) do
    if not b.distractor and not b.covered then blocks[#blocks + 1] = b end
  end
  return blocks, all
end

--- The blocks sorted by rainbow order (a new list).
---@param blocks Block[]
---@return Block[]
function M.by_rainbow(blocks)
  local list = {}
  for i, b in ipairs(blocks) do list[i] = b end
  table.sort(list, function(a, b) return M.rank(a.colour) < M.rank(b.colour) end)
  return list
end

--- The first spot of xs × ys where a block of `side` can be set down on a surface `z` mm up
--- (the top of a stack being built); nil if none is.
---@param xs number[] mm
---@param ys number[] mm
---@param z number mm, the surface
---@param side number mm, the block's side
---@return number[]|nil spot {x, y}
function M.reachable_spot(xs, ys, z, side)
  for _, y in ipairs(ys) do
    for _, x in ipairs(xs) do
      if motion.reachable(x, y, z + side / 2 + motion.clearance) then return { x, y } end
    end
  end
end

--- Cells every `step` mm over the board where a large block on the board can be picked and
--- set down, away (`mm`) from the points of `avoid`: first those of the middle of the board
--- (120–380 mm out, within 340 mm to either side), then the rest of the board the arm reaches
--- (an arm with a shorter reach, the RX200, needs them sooner).
---@param step number mm
---@param avoid number[][]|nil points {x, y} to keep away from
---@param mm number
---@return number[][] cells
function M.cells(step, avoid, mm)
  local list = {}
  local function consider(x, y)
    for _, p in ipairs(avoid or {}) do
      if math.sqrt((x - p[1]) ^ 2 + (y - p[2]) ^ 2) < mm then return end
    end
    if motion.reachable(x, y, M.side("large") / 2) then list[#list + 1] = { x, y } end
  end
  local function middle(x, y) return x >= 120 and x <= 380 and y >= -340 and y <= 340 end
  for x = 120, 380, step do
    for y = -340, 340, step do consider(x, y) end
  end
  local b = config.workcell.board
  for x = b.x[1] + step / 2, b.x[2] - step / 2, step do
    for y = b.y[1] + step / 2, b.y[2] - step / 2, step do
      if not middle(x, y) then consider(x, y) end
    end
  end
  return list
end

--- The first of `cells` with no piece of `all` within `mm` of it.
---@param cells number[][]
---@param all Block[]
---@param mm number
---@return number[]|nil cell
function M.free_cell(cells, all, mm)
  for _, c in ipairs(cells) do
    if motion.cell_free(c, all, mm) then return c end
  end
end

--- Picks `b` and places it; an error (the reason) if that fails.
---@param b Block
---@param x number mm
---@param y number mm
---@param z number mm, the surface
---@param yaw number|nil rad
---@param exact boolean|nil
function M.move(b, x, y, z, yaw, exact)
  local ok, why = motion.pick_and_place(b, x, y, z, yaw, exact)
  if not ok then
    error(string.format("moving the %s %s block from (%.0f, %.0f) to (%.0f, %.0f, %.0f): %s",
      b.colour, b.size, b.x, b.y, x, y, z, why), 0)
  end
end

--- Takes the starting stacks apart: every block standing on another (and not `keep(b)`) goes
--- to a free cell of `cells`, until every block stands on the board; the number of moves.
---@param cells number[][]
---@param keep (fun(b: Block): boolean)|nil blocks to leave stacked
---@return integer moves
function M.unstack(cells, keep)
  local moves = 0
  for _ = 1, 40 do
    local blocks, all = M.look()
    local todo
    for _, b in ipairs(blocks) do
      if b.grabbable and b.level > 0 and not (keep and keep(b)) then todo = b break end
    end
    if not todo then return moves end
    local cell = M.free_cell(cells, all, 75)
    if not cell then error("no free cell left to set a stacked block down", 0) end
    M.move(todo, cell[1], cell[2], 0)
    moves = moves + 1
  end
  error("the stacks did not come apart in 40 moves", 0)
end

return M
