-- Room for the gripper: what the station knows stands on the board (the simulator's own pieces,
-- where there is a simulator, and what the camera saw last, less what was moved since), and
-- whether a block set down at a spot, or the open jaws and the palm around it, would touch any
-- of it. motion.place and motion.pick_and_place ask before anything moves.
--
--   local room = require("room")
--   local why = room.in_the_way({x = 250, y = 0, z = 0, yaw = 0, side = 38})
--   if why then log.warn(why) end
local M = {
  margin = 1,  -- mm kept between the open fingers and a piece (vision's error is about 1 mm)
  support_mm = 8, -- mm: a piece whose top is this near the surface (or below) is what the block
                  -- goes onto (a stack's top is seen and reckoned a few mm apart), not in the way
  moves = {},  -- what motion moved: {from = {x, y, z}, to = {x, y, z, yaw, side, colour}, look}
}

--- A rectangle on the board: centre (mm), its first axis at `yaw` (rad), half-extents `a`
--- along that axis and `b` across it (mm).
---@param x number
---@param y number
---@param yaw number
---@param a number
---@param b number
---@return table rect
local function rect(x, y, yaw, a, b)
  return { x = x, y = y, ux = math.cos(yaw), uy = math.sin(yaw), a = a, b = b }
end

--- The four corners of a rectangle.
---@param r table
---@return number[][] corners {x, y} each
local function corners(r)
  local vx, vy = -r.uy, r.ux
  local out = {}
  for _, s in ipairs({ { 1, 1 }, { 1, -1 }, { -1, -1 }, { -1, 1 } }) do
    out[#out + 1] = { r.x + s[1] * r.a * r.ux + s[2] * r.b * vx, r.y + s[1] * r.a * r.uy + s[2] * r.b * vy }
  end
  return out
end

--- The least and greatest of the corners `cs` along the axis `ax`.
---@param cs number[][]
---@param ax number[]
---@return number lo
---@return number hi
local function span(cs, ax)
  local lo, hi = math.huge, -math.huge
  for _, c in ipairs(cs) do
    local d = c[1] * ax[1] + c[2] * ax[2]
    lo, hi = math.min(lo, d), math.max(hi, d)
  end
  return lo, hi
end

--- Whether two rectangles overlap (no axis of either separates them).
---@param p table
---@param q table
---@return boolean
function M.overlap(p, q)
  local cp, cq = corners(p), corners(q)
  for _, r in ipairs({ p, q }) do
    for _, ax in ipairs({ { r.ux, r.uy }, { -r.uy, r.ux } }) do
      local plo, phi = span(cp, ax)
      local qlo, qhi = span(cq, ax)
      if phi <= qlo or qhi <= plo then return false end
    end
  end
  return true
end

--- The footprint of a piece (a Block of vision's or a WorldPiece of the simulator's): a cube's
--- square at its yaw; another shape's longer and shorter sides where they are known, else a
--- square round it that holds it at any turn.
---@param p table
---@return table rect
local function footprint(p)
  if p.size ~= nil or p.shape == "cube" then
    local h = (p.side_mm or config.workcell.cubes.large) / 2
    return rect(p.x, p.y, p.yaw or 0, h, h)
  end
  if p.length and p.width then return rect(p.x, p.y, p.long_yaw or 0, p.length / 2, p.width / 2) end
  local h = (p.side_mm or config.workcell.cubes.large) / 2 * math.sqrt(2)
  return rect(p.x, p.y, 0, h, h)
end

--- Whether the point p (x, y, z) is where a move's end `e` was (within 10 mm).
---@param p table
---@param e table
---@return boolean
local function same_spot(p, e)
  return (p.x - e.x) ^ 2 + (p.y - e.y) ^ 2 < 100 and math.abs(p.z - e.z) < 10
end

--- Records a move motion made (after its place): a piece taken from `from` ({x, y, z} of its
--- top) and set down at `to` ({x, y, z = its top, yaw, side, colour}).
---@param from table
---@param to table
function M.moved(from, to)
  local _, look = vision.last()
  M.moves[#M.moves + 1] = { from = from, to = to, look = look }
end

--- What the station knows stands on the board: {rect, top, colour, x, y} each. The
--- simulator's own list where there is one (it knows everything); else the camera's last look,
--- less what motion took away since and with what it put down since.
---@return table[] pieces
function M.pieces()
  local out = {}
  local function add(p, top, r)
    out[#out + 1] = { rect = r or footprint(p), top = top, colour = p.colour or "unknown", x = p.x, y = p.y }
  end
  -- Not on a real station, nor while a competition event runs (world.* raises there).
  local known, truth = pcall(world.blocks)
  if known and truth then
    for _, p in ipairs(truth) do
      if not p.held then add(p, p.z) end
    end
    return out
  end
  local seen, look = vision.last()
  local since = {}
  for _, m in ipairs(M.moves) do
    if m.look >= look then since[#since + 1] = m end
  end
  for _, p in ipairs(seen) do
    local gone = false
    for _, m in ipairs(since) do
      if same_spot(p, m.from) then gone = true end
    end
    if not gone then add(p, p.z) end
  end
  for i, m in ipairs(since) do
    local gone = false
    for j = i + 1, #since do
      if same_spot(m.to, since[j].from) then gone = true end
    end
    if not gone then
      add(m.to, m.to.z, rect(m.to.x, m.to.y, m.to.yaw, m.to.side / 2, m.to.side / 2))
    end
  end
  return out
end

--- Why a block set down at `spot` ({x, y, z = the surface, yaw = its faces, side}, mm and rad)
--- would touch what stands there — its own body, the open fingers (across its faces at
--- yaw + 90°) or the palm above them — or nil when there is room. `except` ({x, y, z} of a top)
--- is a piece left out (the one about to be picked and moved). `pieces` as M.pieces gives
--- (found now if nil).
---@param spot {x: number, y: number, z: number, yaw: number, side: number}
---@param except table|nil
---@param pieces table[]|nil
---@return string|nil why
function M.in_the_way(spot, except, pieces)
  local g = config.robot.gripper
  if not g then return nil end
  local grasp = spot.z + spot.side / 2
  local tips = grasp - g.finger_tip_mm
  local palm_bottom = tips + g.finger_len_mm
  local jaw = spot.yaw + math.pi / 2
  local off = g.stroke_mm / 2 + g.finger_thick_mm / 2
  local fa, fb = g.finger_thick_mm / 2 + M.margin, g.finger_wide_mm / 2 + M.margin
  local fingers = {
    rect(spot.x + off * math.cos(jaw), spot.y + off * math.sin(jaw), jaw, fa, fb),
    rect(spot.x - off * math.cos(jaw), spot.y - off * math.sin(jaw), jaw, fa, fb),
  }
  local palm = rect(spot.x, spot.y, jaw, g.palm_width_mm / 2, g.palm_depth_mm / 2)
  local body = rect(spot.x, spot.y, spot.yaw, spot.side / 2, spot.side / 2)
  for _, p in ipairs(pieces or M.pieces()) do
    -- What it goes onto (a top within M.support_mm of the surface, as seen or stacked) and the
    -- piece being moved are not in the way.
    local support = p.top <= spot.z + M.support_mm
    if not support and not (except and same_spot({ x = p.x, y = p.y, z = p.top }, except)) then
      local what = string.format("a %s piece at (%.0f, %.0f) mm, its top at z = %.0f mm",
        p.colour, p.x, p.y, p.top)
      if M.overlap(body, p.rect) then
        return "the spot is taken: " .. what
      end
      if p.top > tips and (M.overlap(fingers[1], p.rect) or M.overlap(fingers[2], p.rect)) then
        return what .. ", stands where the open jaws go"
      end
      if p.top > palm_bottom and M.overlap(palm, p.rect) then
        return what .. ", stands under the gripper's palm"
      end
    end
  end
  return nil
end

return M
