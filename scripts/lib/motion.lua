-- Pick and place with top-down grasps (Checkpoint 3).
--
--   local motion = require("motion")
--   local ok, err = motion.pick(block)          -- a block from vision.blocks()
--   ok, err = motion.place(x, y, z, yaw)        -- z: the surface it goes on (0 = the board)
--
--   motion.clear_view()                         -- the arm out of the camera's way, to look
--
-- Each move goes above the target (approach, default 60 mm), straight down, grips or releases,
-- and straight back up, with the tool pointing down, the wrist yaw square to the block's faces
-- (of the four that are, the one nearest the current wrist) and the IK branch nearest the
-- current joints. Every pose is checked for an IK solution before the arm moves, so an
-- unreachable target returns nil and the reason with the arm where it was. Every move still
-- passes the safety layer (limits, speed, workspace).
local M = {
  approach = 60,    -- mm above the grasp point to come from and go back to
  clearance = 1.5,  -- mm between the held block and the surface when it is released
  travel = 150,     -- mm: the least height for moves between targets
  speed = nil,      -- joint speed of the joint-space moves (rad/s); nil = the station's default
  line_speed = nil, -- tool speed of the straight moves (mm/s); nil = the station's default
  held = nil,       -- the block being carried (set by pick, cleared by place)
  left = nil,       -- {x, y, z} where the last place let go (mm), until home rises clear of it
  compensate = true, -- aim with the station's fitted sag model (kin.sag()); false: FK alone
}

local quarter = math.pi / 2
local room = require("room")

--- `v` as an argument error names it: a string quoted, anything else as tostring gives it.
---@param v any
---@return string
local function shown(v)
  return type(v) == "string" and string.format("the string %q", v) or tostring(v)
end

--- Raises an error at the line that called the library function `fname` (level 3: the caller
--- of the function that called this) when `v` is not a finite number.
---@param fname string
---@param name string
---@param v any
local function number_arg(fname, name, v)
  if type(v) ~= "number" or v ~= v or v == math.huge or v == -math.huge then
    error(string.format("motion.%s: %s must be a number (mm or rad), got %s", fname, name, shown(v)), 3)
  end
end

--- Raises an error at the caller of `fname` unless `block` is a block table (from
--- vision.blocks() or world.blocks(): x, y, z numbers).
---@param fname string
---@param block any
local function block_arg(fname, block)
  if type(block) ~= "table" then
    error(string.format(
      "motion.%s: give a block from vision.blocks() (a table with x, y, z), got %s", fname, shown(block)), 3)
  end
  for _, k in ipairs({ "x", "y", "z" }) do
    if type(block[k]) ~= "number" then
      error(string.format("motion.%s: the block has no number %s (mm): give a block from vision.blocks()",
        fname, k), 3)
    end
  end
end

--- The joints to command for IK's joints `q`: with this station's fitted sag model (calib.volume)
--- the ones that make the sagging arm really arrive (arm.move_to and arm.move_line aim the same
--- way by themselves); without one, `q`.
---@param q Joints
---@return Joints
local function aimed(q)
  if M.compensate and kin.sag() then return assert(kin.compensate(q)) end
  return q
end

--- A tool-down pose at (x, y, z) mm with the wrist at `yaw`.
---@param x number
---@param y number
---@param z number
---@param yaw number rad
---@return Pose
local function pose(x, y, z, yaw)
  return { x = x, y = y, z = z, roll = math.pi, pitch = 0, yaw = yaw }
end

--- An angle wrapped to [-π, π).
---@param a number rad
---@return number
local function wrap(a)
  return (a + math.pi) % (2 * math.pi) - math.pi
end

--- Euclidean distance of two joint vectors.
---@param a number[]
---@param b number[]
---@return number rad
local function distance(a, b)
  local d = 0
  for i = 1, #a do d = d + (a[i] - b[i]) ^ 2 end
  return math.sqrt(d)
end

--- The wrist yaws a grasp at `yaw` may use: yaw + k·90°, or yaw + k·180° when `exact` (the
--- jaws must close across one particular pair of faces).
---@param yaw number rad
---@param exact boolean|nil
---@return number[] yaws rad
local function yaws(yaw, exact)
  local out = {}
  for k = -2, 2 do
    if not (exact and k % 2 ~= 0) then out[#out + 1] = wrap(yaw + k * quarter) end
  end
  return out
end

--- The IK solutions of the poses at `heights` over (x, y) for the yaw among `yaws(yaw, exact)`
--- whose first solution is nearest the current joints; nil and why if one of them is
--- unreachable. `blocked(a)`, if given, says why the yaw a cannot be used (nil: it can).
---@param x number mm
---@param y number mm
---@param heights number[] mm, in the order they are visited
---@param yaw number rad
---@param exact boolean|nil
---@param blocked (fun(a: number): string|nil)|nil
---@return {yaw: number, q: number[][]}|nil plan
---@return string|nil why
local function plan(x, y, heights, yaw, exact, blocked)
  local here = arm.joints()
  local best, best_cost, why = nil, math.huge, nil
  for _, a in ipairs(yaws(yaw, exact)) do
    local no = blocked and blocked(a)
    if no then
      why = string.format("cannot put it at (%.1f, %.1f): %s", x, y, no)
      goto continue
    end
    local qs, cost = {}, 0
    local seed = here
    for i, z in ipairs(heights) do
      local sols, err = kin.ik(pose(x, y, z, a), { seed = seed })
      if not sols then
        why = string.format("(%.1f, %.1f, %.1f) mm is out of reach: %s", x, y, z, err)
        qs = nil
        break
      end
      qs[i] = sols[1]
      cost = cost + distance(seed, sols[1])
      seed = sols[1]
    end
    if qs and cost < best_cost then best, best_cost = { yaw = a, q = qs }, cost end
    ::continue::
  end
  if not best then return nil, why end
  return best
end

--- The joint-move options of this module (its speed), or nil for the station's.
---@return MoveOptions|nil
local function opts()
  return M.speed and { speed = M.speed } or nil
end

--- The straight-move options of this module: its line speed (nil: the station's) and whether
--- the line is aimed with the sag model.
---@return MoveOptions|nil
local function line_opts()
  return { speed = M.line_speed, compensated = M.compensate }
end

--- Straight up from where the tool is to height z (mm), or as high as the arm reaches here
--- below it; if the line cannot be followed (a wrist turn on the way), the same point in joint
--- space. Nothing happens if the tool is already that high. True, or nil and why.
---@param z number mm
---@return true|nil ok
---@return string|nil why
function M.rise(z)
  local here = arm.pose()
  if here.z >= z - 0.5 then return true end
  local h = z
  while h > here.z + 1 and not kin.ik(pose(here.x, here.y, h, here.yaw), { seed = arm.joints() }) do
    h = h - 20
  end
  if h <= here.z + 1 then return true end
  local up = pose(here.x, here.y, h, here.yaw)
  local ok, err = arm.move_line(up, line_opts())
  if ok then return true end
  -- The same place by another path: detail, not a warning.
  log.debug(string.format("rising from (%.1f, %.1f): %s; moving in joint space instead", here.x, here.y, err))
  local sols, why = kin.ik(up, { seed = arm.joints() })
  if not sols then return nil, "rising: " .. why end
  return arm.move_j(aimed(sols[1]), opts())
end

-- The open fingers reach this far below the grasp point's height over what they let go
-- (a large block's half side and the fingertips' reach past the grasp point): rising less than
-- this leaves them around it.
local STRADDLE = config.workcell.cubes.large / 2 + config.robot.gripper.finger_tip_mm

--- Slides the open gripper a stroke's width along the tool's x: out from around what it straddles,
--- between the jaws' faces (across them it would knock it), where it cannot rise clear (near
--- the top of the arm's reach). The way toward the home pose first, so that the way on leads
--- away from what it left; the other way if that line is out of reach (at the very top of the
--- reach one of them can be). True, or nil and why.
---@return true|nil ok
---@return string|nil why
function M.slide_out()
  local here = arm.pose()
  local home = kin.fk(config.robot.poses.home)
  local dx, dy = math.cos(here.yaw), math.sin(here.yaw)
  local stroke = config.robot.gripper.stroke_mm
  local s = ((home.x - here.x) * dx + (home.y - here.y) * dy > 0) and stroke or -stroke
  local ok, err = arm.move_line(pose(here.x + s * dx, here.y + s * dy, here.z, here.yaw), line_opts())
  if ok then return true end
  log.debug(string.format("sliding out toward home: %s; the other way instead", err))
  local ok2, err2 = arm.move_line(pose(here.x - s * dx, here.y - s * dy, here.z, here.yaw), line_opts())
  if ok2 then return true end
  return nil, string.format("cannot slide out either way: %s; %s", err, err2)
end

--- Home, after rising clear of what the gripper just left (an approach height above the tool,
--- or the travel height), so the way home does not sweep the open jaws through a stack. (A
--- place with a short approach has already slid out from around its block.)
---@return true|nil ok
---@return string|nil why
function M.home()
  local here = arm.pose()
  local want = math.max(here.z + M.approach, M.travel)
  local ok, err = M.rise(want)
  if not ok then return nil, err end
  -- At the top of the reach (a 5-joint arm over a tall tower) there may be no rising at all:
  -- the way home from beside what the fingers just left would sweep them through it.
  local g = config.robot.gripper
  local left = M.left
  local beside = left and math.abs(here.z - left.z) < STRADDLE + 5
    and math.sqrt((here.x - left.x) ^ 2 + (here.y - left.y) ^ 2) < g.stroke_mm + g.finger_thick_mm
  if beside and want > here.z + STRADDLE and arm.pose().z < here.z + STRADDLE then
    return nil, string.format(
      "cannot rise clear of what the gripper left at (%.0f, %.0f, %.0f): no pose above is in reach; staying rather than sweep it",
      here.x, here.y, here.z)
  end
  M.left = nil
  return arm.home(opts())
end

--- Moves the arm out of the camera's view of the board, to the robot's `clear` pose
--- (config/arm/*.toml, [poses]), by way of home (rising clear of what the gripper just left
--- first, as M.home does): the way from home to the clear pose is known, the way from anywhere
--- is not (from the top of a tower the arm cannot rise, and a joint move sweeps the jaws
--- through it). The arm is in the picture and hides what is under it: call this before
--- vision.blocks() or calib.from_tags(). Nothing happens if the arm is there already. True, or
--- nil and why.
---@return true|nil ok
---@return string|nil why
function M.clear_view()
  local clear = config.robot.poses.clear
  if not clear then
    return nil, "this robot has no clear pose: add [poses] clear = [...] to its config (config/arm/"
      .. config.robot.name .. ".toml)"
  end
  local here = arm.joints()
  local far = 0
  for i, q in ipairs(clear) do far = math.max(far, math.abs(q - here[i])) end
  if far < 1e-3 then return true end
  local ok, err = M.home()
  if not ok then return nil, err end
  return arm.move_j(clear, opts())
end

-- How far beside the target a crossing at the top of the reach ends (mm).
local BESIDE_MM = 50

--- Joints for the pose `BESIDE_MM` from (x, y) toward where the tool is now, at height `h`,
--- with the target's yaw (nil if out of reach or the tool is right above the target).
---@param x number mm
---@param y number mm
---@param here table the tool's pose now (arm.pose())
---@param h number mm
---@param p table the target's plan (its yaw and joints)
---@return number[]|nil joints rad
local function beside(x, y, here, h, p)
  local dx, dy = here.x - x, here.y - y
  local d = math.sqrt(dx * dx + dy * dy)
  if d < 1 then return nil end
  local sols = kin.ik(pose(x + dx / d * BESIDE_MM, y + dy / d * BESIDE_MM, h, p.yaw), { seed = p.q[1] })
  return sols and sols[1]
end

--- Above (x, y), down to z, act, and back up: the shared part of pick and place. If the arm is
--- lower than the target's approach height it first rises straight up where it is; then it
--- crosses in joint space to above the target and comes straight down.
---@param x number mm
---@param y number mm
---@param z number mm, the grasp point's height
---@param yaw number rad
---@param act function what to do down there (close or open the gripper)
---@param exact boolean|nil
---@param blocked (fun(a: number): string|nil)|nil as for plan
---@return true|nil ok
---@return string|nil why
local function visit(x, y, z, yaw, act, exact, blocked)
  local above = math.max(z + M.approach, M.travel)
  local here = arm.pose()
  local p, why = plan(x, y, { above, z }, yaw, exact, blocked)
  if not p then return nil, why end
  local function step(what, ok, err)
    if ok then return true end
    local q = arm.joints()
    local t = {}
    for i = 1, #q do t[i] = string.format("%.4f", q[i]) end
    return nil, string.format("%s (%.1f, %.1f) from joints [%s]: %s", what, x, y, table.concat(t, ", "), err)
  end
  -- Straight down; where a line cannot be followed (a wrist flip on the way), the planned
  -- joints for its end are reached in joint space instead (the same x, y).
  local function line(what, z_to, q)
    local ok2, err2 = arm.move_line(pose(x, y, z_to, p.yaw), line_opts())
    if ok2 then return true end
    log.debug(string.format("%s (%.1f, %.1f): %s; moving in joint space instead", what, x, y, err2))
    return step(what, arm.move_j(aimed(q), opts()))
  end
  local ok, err = M.rise(above)
  if not ok then return nil, err end
  -- Coming from higher up (off a tall stack), cross at about the height the tool is at and come
  -- down over the target, so the crossing does not sweep low past the stack it leaves.
  local cross
  for h = here.z, above + 10, -20 do
    local sols = kin.ik(pose(x, y, h, p.yaw), { seed = p.q[1] })
    if sols then cross = { h = h, q = sols[1] } break end
  end
  -- A short approach (the top of the reach) leaves only millimetres between what is held and
  -- the stack below, and a joint-space move can dip a few millimetres on its way: the crossing
  -- ends beside the target at that height, and the last stretch is a straight line.
  local side_q = not cross and M.approach < STRADDLE and beside(x, y, here, above, p)
  if cross then
    ok, err = step("crossing to", arm.move_j(aimed(cross.q), opts()))
    if ok then ok, err = line("coming down to", above, p.q[1]) end
  elseif side_q then
    ok, err = step("crossing to", arm.move_j(aimed(side_q), opts()))
    if ok and not arm.move_line(pose(x, y, above, p.yaw), line_opts()) then
      ok, err = step("crossing to", arm.move_j(aimed(p.q[1]), opts()))
    end
  else
    ok, err = step("crossing to", arm.move_j(aimed(p.q[1]), opts()))
  end
  if not ok then return nil, err end
  ok, err = line("descending to", z, p.q[2])
  if not ok then return nil, err end
  act()
  return line("leaving", above, p.q[1])
end

--- The side of `block` (mm): its `side_mm`, else the side of its `size` class (large when it
--- gives neither), from config.workcell.cubes.
---@param block table
---@return number
function M.side_of(block)
  if type(block.side_mm) == "number" then return block.side_mm end
  return config.workcell.cubes[block.size or "large"] or config.workcell.cubes.large
end

--- Picks `block` (fields x, y, z = its top, yaw, side_mm or size) with a top-down grasp at its
--- centre. With `block.exact` the jaws close across the faces at `yaw` + 90° and not any pair
--- (a piece longer than the jaws open: give its long_yaw). Returns true, or nil and the reason
--- (nothing moved if it was unreachable).
---@param block table {x, y, z = top, yaw, side_mm or size, exact?, colour?}
---@return true|nil ok
---@return string|nil why
function M.pick(block)
  block_arg("pick", block)
  if M.held then return nil, "already holding a block: place it first" end
  local side = M.side_of(block)
  local z = block.z - side / 2
  local ok, err = arm.open_gripper()
  if not ok then return nil, err end
  ok, err = visit(block.x, block.y, z, block.yaw or 0, function() arm.close_gripper() end, block.exact)
  if not ok then return nil, err end
  M.held = { side = side, yaw = block.yaw or 0, colour = block.colour,
    from = { x = block.x, y = block.y, z = block.z } }
  return true
end

--- Places the held block on the surface at height z (mm; 0 is the board, a block's top to
--- stack), centred on (x, y), its faces at `yaw` (default: as it was picked). With `exact`
--- the jaws open along yaw + 90° only (not any quarter turn of it): to set a block beside
--- another in a line (yaw along the line), the open jaws must not reach the neighbour.
---@param x number mm
---@param y number mm
---@param z number mm, the surface it goes on
---@param yaw number|nil rad
---@param exact boolean|nil
---@return true|nil ok
---@return string|nil why
function M.place(x, y, z, yaw, exact)
  number_arg("place", "x", x)
  number_arg("place", "y", y)
  number_arg("place", "z", z)
  if yaw ~= nil then number_arg("place", "yaw", yaw) end
  if not M.held then return nil, "not holding a block: pick one first" end
  local held = M.held
  local at = z + held.side / 2 + M.clearance
  -- Of the wrist's turns, only those where the block, the open jaws and the palm have room.
  local pieces = room.pieces()
  local function blocked(a)
    -- Where the held block was is free now (the camera's last look still shows it there).
    return room.in_the_way({ x = x, y = y, z = z, yaw = a, side = held.side }, held.from, pieces)
  end
  local ok, err = visit(x, y, at, yaw or held.yaw, function() arm.open_gripper() end, exact, blocked)
  if not ok then return nil, err end
  M.held = nil
  room.moved(held.from, { x = x, y = y, z = z + held.side, yaw = yaw or held.yaw, side = held.side,
    colour = held.colour })
  -- Where the open fingers let go (M.home will not sweep them through it).
  M.left = { x = x, y = y, z = at }
  -- A short approach (near the top of the reach) leaves the open fingers around the block.
  if M.approach < STRADDLE then return M.slide_out() end
  return true
end

--- Picks `block` and places it at (x, y) on the surface at height z, after checking that both
--- ends are within reach (so nothing moves for an impossible request); `yaw` and `exact` as
--- for place.
---@param block table as for pick
---@param x number mm
---@param y number mm
---@param z number mm, the surface it goes on
---@param yaw number|nil rad
---@param exact boolean|nil
---@return true|nil ok
---@return string|nil why
function M.pick_and_place(block, x, y, z, yaw, exact)
  block_arg("pick_and_place", block)
  number_arg("pick_and_place", "x", x)
  number_arg("pick_and_place", "y", y)
  number_arg("pick_and_place", "z", z)
  if yaw ~= nil then number_arg("pick_and_place", "yaw", yaw) end
  local side = M.side_of(block)
  local ok, why = M.reachable(block.x, block.y, block.z - side / 2)
  if not ok then return nil, "cannot pick it: " .. why end
  ok, why = M.reachable(x, y, z + side / 2 + M.clearance)
  if not ok then return nil, "cannot put it there: " .. why end
  ok, why = M.room_at(x, y, z, yaw or block.yaw or 0, exact, side, block)
  if not ok then return nil, "cannot put it there: " .. why end
  ok, why = M.pick(block)
  if not ok then return nil, why end
  return M.place(x, y, z, yaw, exact)
end

--- True if a block of `side` (mm) set down at (x, y) on the surface at height z, its faces at
--- one of the turns of `yaw` that place allows (see motion.place; `exact`), leaves room for it,
--- the open jaws and the palm among what the station knows stands there (the simulator's
--- pieces, the camera's last look); `except` (a block) is left out, as the one to be moved.
--- False and why not otherwise.
---@param x number mm
---@param y number mm
---@param z number mm, the surface
---@param yaw number rad
---@param exact boolean|nil
---@param side number mm
---@param except table|nil {x, y, z = its top}
---@return boolean ok
---@return string|nil why
function M.room_at(x, y, z, yaw, exact, side, except)
  local pieces = room.pieces()
  local why
  for _, a in ipairs(yaws(yaw, exact)) do
    why = room.in_the_way({ x = x, y = y, z = z, yaw = a, side = side }, except, pieces)
    if not why then return true end
  end
  return false, why
end

--- True if no block of `blocks` (from vision.blocks) has its centre within `mm` of the cell
--- {x, y} (the room a placed block and the open jaws need); `except` is left out.
---@param cell number[] {x, y} mm
---@param blocks Block[]
---@param mm number
---@param except Block|nil
---@return boolean
function M.cell_free(cell, blocks, mm, except)
  for _, b in ipairs(blocks) do
    if b ~= except and math.sqrt((b.x - cell[1]) ^ 2 + (b.y - cell[2]) ^ 2) < mm then return false end
  end
  return true
end

--- True if a top-down grasp at (x, y, z) and its approach are within reach. It waits one tick
--- first: scripts search many points with it, and each answer is several IK solves, so a long
--- search must yield to stay within the watchdog's budget on a loaded machine.
---@param x number mm
---@param y number mm
---@param z number mm
---@return boolean ok
---@return string|nil why
function M.reachable(x, y, z)
  time.sleep(0)
  local p, why = plan(x, y, { math.max(z + M.approach, M.travel), z }, 0)
  if p then return true end
  return false, why
end

return M
