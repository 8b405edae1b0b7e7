-- "To the sky" (competition E3, 2024-10/2025): one tower of large blocks, as tall as the arm can
-- build. Vision only. The tower goes where the arm reaches highest with a top-down grasp; the
-- tallest tower it can physically build there follows from its kinematics (logged).
local motion = require("motion")
local board = require("board")
assert(motion.clear_view())
assert(calib.from_tags())
calib.fit_depth()

local SIDE = board.side("large")
-- The least approach a top block needs: the held block comes straight down from this far above
-- where it rests, so only this much must clear the tower's top.
local FINAL = 10
-- The approach (mm) for placing the k-th block at (x, y): 60 where the arm reaches that high,
-- less near the top of its reach, down to FINAL; nil where even that is out of reach.
local function approach_for(x, y, k)
  local z = SIDE * (k - 1) + SIDE / 2 + motion.clearance
  for a = 60, FINAL, -10 do
    motion.approach = a
    local ok = motion.reachable(x, y, z)
    motion.approach = 60
    if ok then return a end
  end
end
-- The spot and height: the most blocks k such that placing the k-th (its bottom at 38·(k−1))
-- and its approach are reachable with the tool pointing down.
local function tallest_at(x, y)
  local k = 0
  while approach_for(x, y, k + 1) do k = k + 1 end
  return k
end
local spot, most = nil, 0
for _, x in ipairs({ 120, 160, 200, 240 }) do
  for _, y in ipairs({ -60, 0, 60 }) do
    local k = tallest_at(x, y)
    if k > most then spot, most = { x, y }, k end
  end
end
log.info(string.format("the tallest tower the arm can build: %d large blocks (%d mm) at (%d, %d)",
  most, most * SIDE, spot[1], spot[2]))

-- A block nearer the spot than this is in the way of the open jaws there (half a block's
-- diagonal, half the stroke, a finger and 5 mm to spare).
local gripper = config.robot.gripper
local CLEAR = SIDE * math.sqrt(2) / 2 + gripper.stroke_mm / 2 + gripper.finger_thick_mm + 5
local function far_from_spot(b)
  return math.sqrt((b.x - spot[1]) ^ 2 + (b.y - spot[2]) ^ 2) > CLEAR
end
local function in_the_way(blocks)
  for _, b in ipairs(blocks) do
    if not far_from_spot(b) then return b end
  end
end

-- Clear the spot: a block standing there goes to a free cell first.
local cells = board.cells(60, { spot }, 100)
for _ = 1, 4 do
  local blocks, all = board.look()
  local b = in_the_way(blocks)
  if not b then break end
  local cell = board.free_cell(cells, all, 75)
  if not cell then error("no free cell to clear the tower's spot", 0) end
  log.info(string.format("clearing the spot: the %s block moves to (%d, %d)", b.colour, cell[1], cell[2]))
  board.move(b, cell[1], cell[2], 0)
end
local height = 0
-- Set when the top block is down but the gripper cannot leave it (see below).
local stuck = false
for _ = 1, 40 do
  if height >= most then break end
  -- No clear_view here: the tower stands beside the clear pose, the way there from its top
  -- sweeps the jaws through it, and the arm over the tower hides little of the board.
  local blocks = assert(vision.blocks())
  local candidate
  for _, b in ipairs(blocks) do
    if b.size == "large" and b.grabbable and far_from_spot(b) then candidate = b break end
  end
  if not candidate then break end
  -- Near the top of the arm's reach the held block comes down from less high.
  motion.approach = approach_for(spot[1], spot[2], height + 1)
  local ok, why = motion.pick_and_place(candidate, spot[1], spot[2], SIDE * height)
  motion.approach = 60
  if not ok and not motion.held and height + 1 == most then
    -- The top block is down (the gripper let go of it) but the open jaws cannot slide out
    -- from around it at the very top of the reach: the tower is done, the gripper stays
    -- where it is rather than sweep the tower on a way out that IK cannot give.
    height = height + 1
    log.warn("the top block is placed; the open gripper stays around it: " .. tostring(why))
    stuck = true
    break
  end
  if not ok then error(why, 0) end
  height = height + 1
  log.info(string.format("tower: %d", height))
end
-- Home, as before: the clear pose stands beside the tower (the camera judge may count fewer
-- pieces than the simulator; the arm hides part of the tower's top).
if not stuck then
  local ok, why = motion.home()
  if not ok then log.warn("the arm stays at the tower: " .. tostring(why)) end
end
log.info(string.format("finished with a tower of %d", height))
