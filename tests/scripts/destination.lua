-- A destination with no room for the block, the open jaws or the palm is refused before
-- anything moves; where another turn of the wrist has room, that turn is taken.
local motion = require("motion")
local function piece(colour)
  for _, b in ipairs(world.blocks()) do if b.colour == colour then return b end end
end
local before = arm.joints()
-- The blue block stands 50 mm from (250, 0) along y: jaws closing along y would hit it.
local ok, why = motion.pick_and_place(piece("red"), 250, 0, 0, 0, true)
assert(not ok and why:find("cannot put it there: a blue piece at %(250, 50%) mm, its top at z = 38 mm, stands where the open jaws go"), tostring(why))
ok, why = motion.pick_and_place(piece("red"), 250, 25, 0, 0)
assert(not ok and why:find("the spot is taken: a blue piece"), tostring(why))
-- Stacked on the blue block is no problem: it is the surface.
assert(motion.room_at(250, 50, 38, 0, false, 38))
local after = arm.joints()
for i = 1, #before do assert(before[i] == after[i], "the arm moved") end
-- With the jaws across x there is room.
assert(motion.pick_and_place(piece("red"), 250, 0, 0, 0))
-- The red block, moved: where it was is free again, where it went is taken.
ok, why = motion.room_at(300, -100, 0, 0, false, 38)
assert(ok, why)
ok, why = motion.room_at(250, 10, 0, 0, false, 38)
assert(not ok and why:find("the spot is taken"), tostring(why))
-- The camera's last look is a list of its own (what a real station checks against).
assert(motion.clear_view())
assert(calib.from_tags())
local seen = assert(vision.blocks())
local last, look = vision.last()
assert(look >= 1 and #last == #seen and #seen == 3, "three blocks seen, look " .. look)
-- Without the simulator's list (a real station): the look, less what was moved since and with
-- where it went.
local room = require("room")
local real = world.blocks
world.blocks = function() error("no simulator here") end
local red
for _, b in ipairs(last) do if b.colour == "red" then red = b end end
assert(#room.pieces() == 3 and room.in_the_way({ x = red.x, y = red.y, z = 0, yaw = math.pi / 2, side = 38 }))
room.moved({ x = red.x, y = red.y, z = red.z }, { x = 300, y = -100, z = 38, yaw = 0, side = 38, colour = "red" })
assert(#room.pieces() == 3)
assert(room.in_the_way({ x = red.x, y = red.y, z = 0, yaw = math.pi / 2, side = 38 }) == nil, "where it was is free")
why = room.in_the_way({ x = 300, y = -90, z = 0, yaw = 0, side = 38 })
assert(why and why:find("the spot is taken: a red piece at %(300, %-100%)"), tostring(why))
world.blocks = real
log.info("collisions: " .. world.collisions())
assert(world.collisions() == 0)
log.info("destination checks ok")
