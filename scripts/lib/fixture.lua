-- The tagged fixture the gripper holds for the 3-D accuracy study (cp2) and the volume
-- calibration: where the camera sees its tag's centre in the world.
--
--   local fixture = require("fixture")
--   local x, y, z = fixture.seen(5)
--   local view = fixture.observe(5)   -- {pixel = {u, v}, depth = mm}, for calib.volume
local M = {}

--- The camera's view of tag `id` (the fixture's tag): a frame, and when the tracker did not see
--- the tag in it (it looks near the tags it last saw, and the fixture has moved), frames searched
--- whole (three at most: one sees a tag that is in view; the others let a real camera's frame
--- catch up with an arm that has just stopped); nil if it is not seen.
---@param id integer
---@return table|nil tag {id, centre = {u, v}, corners, margin}
local function found(id)
  for attempt = 1, 4 do
    cam.frame({ full_search = attempt > 1 })
    for _, t in ipairs(cam.tags() or {}) do
      if t.id == id then return t end
    end
  end
  return nil
end

--- Where the camera sees tag `id`'s centre (mm, world: its centre pixel and depth through the
--- calibration); nil if it is not seen.
---@param id integer
---@return number|nil x
---@return number|nil y
---@return number|nil z
function M.seen(id)
  local t = found(id)
  if not t then return nil end
  return cam.pixel_to_world(t.centre[1], t.centre[2])
end

--- What the volume calibration needs of a view of tag `id`: its centre pixel (sub-pixel) and
--- the camera depth there (mm, board-corrected); nil and why if the tag or its depth is not seen.
---@param id integer
---@return table|nil view {pixel = {u, v}, depth = mm}
---@return string|nil why
function M.observe(id)
  local t = found(id)
  if not t then return nil, "tag " .. id .. " not seen" end
  local d, why = cam.depth_at(t.centre[1], t.centre[2])
  if not d then return nil, why end
  return { pixel = { t.centre[1], t.centre[2] }, depth = d }
end

return M
