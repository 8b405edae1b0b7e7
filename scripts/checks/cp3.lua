-- Checkpoint 3 acceptance (`armlab check cp3`): IK round trips, reachability, block detection
-- against the simulator's ground truth, and pick-and-place of blocks.
local fkstats = require("fkstats")
local motion = require("motion")
local ctx = ...
local args = (ctx and ctx.args) or {}
local seed = tonumber(args.seed or "1")
math.randomseed(seed)

-- IK round trip: q → FK → IK → FK.
local worst, n = 0, 300
for i = 1, n do
  local q = {}
  for j, lim in ipairs(config.robot.limits) do q[j] = lim.min + (lim.max - lim.min) * math.random() end
  local p = kin.fk(q)
  local sols = kin.ik(p, { seed = q })
  if sols then worst = math.max(worst, kin.distance(kin.fk(sols[1]), p)) else worst = math.huge end
  if i % 100 == 0 then time.sleep(0) end
end
check.criterion("IK round trip", worst < 1e-6, string.format("%.2e mm worst of %d", worst, n), "< 1e-6 mm",
  "FK of the IK solution is the pose asked for")

-- Reachability of top-down grasps over the board's grid (config.workcell.board), and its map:
-- at a large block's centre height.
local wc = config.workcell
local GRASP_Z = wc.cubes.large / 2
local reach, total, map, STEP = 0, 0, {}, wc.board.grid / 2
for y = wc.board.y[1], wc.board.y[2], STEP do
  time.sleep(0) -- a row of IK searches at a time, within the watchdog's budget
  local row = {}
  for x = wc.board.x[1], wc.board.x[2], STEP do
    total = total + 1
    local ok = kin.reachable(x, y, GRASP_Z) and true or false
    if ok then reach = reach + 1 end
    row[#row + 1] = ok
  end
  map[#map + 1] = row
end
check.criterion("top-down reach over the board", reach > 0.5 * total, string.format("%d of %d grid points", reach, total),
  "more than half", string.format("where a large block's centre can be grasped from above (z = %g mm)", GRASP_Z))
local marks = {}
-- The board's tags (config.workcell.tags).
for i, t in ipairs(wc.tags) do
  marks[i] = { x = t.x, y = t.y, label = "tag " .. t.id }
end
local mapped, merr = check.figure("map", "cp3_reach.png", {
  title = string.format("Top-down grasps at z = %g mm: reachable (green) at %d of %d points", GRASP_Z, reach, total),
  x = { wc.board.x[1], wc.board.x[2] }, y = { wc.board.y[1], wc.board.y[2] }, step = STEP, map = map, marks = marks })
check.criterion("reachability map", mapped == true, mapped and "cp3_reach.png" or merr, "written",
  string.format("every %g mm over the board", STEP))

-- Block detection against ground truth (simulator only).
local n_world = world.reset(seed, { blocks = { 6, 10 }, max_stack = 2, distractors = 1 })
if not n_world then
  check.criterion("block detection", nil, "no simulated world", "every block, ≤ 2 mm", "needs ground truth")
  return
end
assert(motion.clear_view())
assert(calib.from_tags())
assert(calib.fit_depth())
local truth = world.blocks()
local found = assert(vision.blocks())
local function covered(p)
  for _, q in ipairs(truth) do
    if q.id ~= p.id and math.abs(q.base_z - p.z) < 1 and math.abs(q.x - p.x) < p.side_mm / 2 and math.abs(q.y - p.y) < p.side_mm / 2 then return true end
  end
  return false
end
local right, total_blocks, cerr, confusion = 0, 0, {}, {}
for _, p in ipairs(truth) do
  if p.shape == "cube" and not covered(p) then
    total_blocks = total_blocks + 1
    local best, bd
    for _, b in ipairs(found) do
      local d = math.sqrt((b.x - p.x) ^ 2 + (b.y - p.y) ^ 2)
      if d < 15 and (not bd or d < bd) then best, bd = b, d end
    end
    local want = p.colour .. " " .. p.size
    local got = best and (best.colour .. " " .. best.size) or "missed"
    confusion[want] = confusion[want] or {}
    confusion[want][got] = (confusion[want][got] or 0) + 1
    if best and got == want then right = right + 1 end
    if best then cerr[#cerr + 1] = bd end
  end
end
local sc = fkstats.summary(#cerr > 0 and cerr or { 0 })
check.criterion("blocks found, colour and size", right == total_blocks, string.format("%d of %d", right, total_blocks),
  "all", "vision.blocks() against the simulator's ground truth")
check.criterion("block centre error", sc.max <= 2, string.format("max %.2f mm, mean %.2f mm", sc.max, sc.mean), "≤ 2 mm", "")
local crow = {}
for want, gots in pairs(confusion) do
  for got, k in pairs(gots) do crow[#crow + 1] = { want, got, k } end
end
table.sort(crow, function(a, b) return a[1] .. a[2] < b[1] .. b[2] end)
check.table("confusion (truth, detected, count)", { "truth", "detected", "count" }, crow)
check.csv("cp3_confusion.csv", { "truth", "detected", "count" }, crow)
-- The confusion matrix as a figure: a row per true colour and size, a column per answer.
local rlabels, clabels, seen = {}, {}, {}
for want, gots in pairs(confusion) do
  rlabels[#rlabels + 1] = want
  for got in pairs(gots) do
    if not seen[got] then seen[got] = true clabels[#clabels + 1] = got end
  end
end
for _, r in ipairs(rlabels) do
  if not seen[r] then seen[r] = true clabels[#clabels + 1] = r end
end
table.sort(rlabels)
table.sort(clabels)
local counts = {}
for i, r in ipairs(rlabels) do
  counts[i] = {}
  for j, c in ipairs(clabels) do counts[i][j] = confusion[r][c] or 0 end
end
local drawn, derr = check.figure("matrix", "cp3_confusion.png", {
  title = string.format("Colour and size: %d of %d visible blocks right", right, total_blocks),
  rows = rlabels, cols = clabels, counts = counts })
check.criterion("confusion matrix figure", drawn == true, drawn and "cp3_confusion.png" or derr, "written", "rows truth, columns detected")

-- Pick-and-place: every grabbable block to a free cell, checked against ground truth.
local cells = {}
for _, x in ipairs({ 160, 240, 320 }) do
  for _, y in ipairs({ -240, -120, 0, 120, 240 }) do cells[#cells + 1] = { x, y } end
end
local moved, placed = 0, 0
local function on_a_cell(b)
  for _, c in ipairs(cells) do
    if math.abs(b.x - c[1]) < 10 and math.abs(b.y - c[2]) < 10 then return true end
  end
  return false
end
for _ = 1, tonumber(args.moves or "4") do
  assert(motion.clear_view())
  local blocks = assert(vision.blocks({ all = true }))
  local pick
  for _, b in ipairs(blocks) do
    -- A block already set on a cell stays (each move is a different block).
    if b.grabbable and not b.distractor and not on_a_cell(b) then pick = b break end
  end
  if not pick then break end
  local cell
  for _, c in ipairs(cells) do
    if motion.cell_free(c, blocks, 80) then cell = c break end
  end
  if not cell then break end
  local ok = motion.pick_and_place(pick, cell[1], cell[2], 0)
  moved = moved + 1
  if ok then
    for _, p in ipairs(world.blocks()) do
      if math.abs(p.x - cell[1]) < 3 and math.abs(p.y - cell[2]) < 3 and p.base_z == 0 then placed = placed + 1 break end
    end
  end
end
check.criterion("pick and place", moved > 0 and placed == moved and world.collisions() == 0,
  string.format("%d of %d placed within 3 mm, %d collisions", placed, moved, world.collisions()),
  "all, no collision", "motion.pick_and_place with vision in the loop")
