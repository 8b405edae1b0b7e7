-- "Sort 'n stack" (competition E1, 2024-10/2025), level 1: the large blocks start in the
-- positive half plane; put them in the negative half plane (y < 0). Vision only.
local motion = require("motion")
local ctx = ...
local level = tonumber((ctx and ctx.args and ctx.args.level) or "1")
if level ~= 1 then error("sort_n_stack: only level 1 is written yet", 0) end
assert(calib.from_tags())
calib.fit_depth()
local cells = {}
for _, y in ipairs({ -140, -220, -300 }) do
  for _, x in ipairs({ 180, 260, 340 }) do
    if motion.reachable(x, y, 19) then cells[#cells + 1] = { x, y } end
  end
end
for _ = 1, 10 do
  local blocks = assert(vision.blocks())
  local todo
  for _, b in ipairs(blocks) do
    if b.y > -40 and b.grabbable then todo = b break end
  end
  if not todo then break end
  local cell
  for _, c in ipairs(cells) do
    if motion.cell_free(c, blocks, 75) then cell = c break end
  end
  if not cell then error("no free cell in the negative half plane", 0) end
  local ok, why = motion.pick_and_place(todo, cell[1], cell[2], 0)
  if not ok then error(why, 0) end
end
arm.home()
log.info("sorted")
