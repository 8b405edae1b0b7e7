-- The tagged fixture the gripper holds for the 3-D accuracy study (cp2) and the volume
-- calibration: where the camera sees its tag's centre in the world.
--
--   local fixture = require("fixture")
--   local x, y, z = fixture.seen(5)
local M = {}

--- Where the camera sees tag `id`'s centre (mm, world: its centre pixel and depth through the
--- calibration), taking frames until the tag tracker has found the moved tag (16 at most, a
--- full search at worst); nil if it is not seen.
---@param id integer
---@return number|nil x
---@return number|nil y
---@return number|nil z
function M.seen(id)
  local found
  for _ = 1, 16 do
    cam.frame()
    for _, t in ipairs(cam.tags() or {}) do
      if t.id == id then found = t end
    end
    if found then break end
  end
  if not found then return nil end
  return cam.pixel_to_world(found.centre[1], found.centre[2])
end

return M
