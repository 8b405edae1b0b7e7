-- A target out of reach is refused with a reason before anything moves.
local motion = require("motion")
local before = arm.joints()
local ok, why = motion.pick({ x = 440, y = 440, z = 38, yaw = 0, size = "large" })
assert(not ok and why:find("out of reach"), tostring(why))
local after = arm.joints()
for i = 1, #before do assert(before[i] == after[i], "the arm moved") end
local r, reason = kin.reachable(440, 440, 19)
assert(r == nil and reason.kind == "unreachable" and reason:find("no top%-down grasp"), tostring(reason))
assert(kin.reachable(250, 0, 19))
log.info("refused: " .. why)
