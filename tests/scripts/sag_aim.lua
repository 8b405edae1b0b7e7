-- Where the sagging arm really lands (world.tool()) when told to go to targets over the board at
-- z 19 (a large block's grasp height) and at z 250: without the fitted sag model (compensated =
-- false) and with it. Prints one AIM line per height and way.
-- An empty board: the tool goes down to z 19 where the stock blocks stand.
world.clear()
local report = {}
for _, z in ipairs({ 19, 250 }) do
  for _, way in ipairs({ "nominal", "aimed" }) do
    local worst, sum, n = 0, 0, 0
    for _, x in ipairs({ 160, 260, 360 }) do
      for _, y in ipairs({ -250, -100, 50, 200 }) do
        local target = { x = x, y = y, z = z, roll = math.pi, pitch = 0, yaw = 0 }
        if kin.ik(target) then
          assert(arm.move_to(target, { compensated = (way == "aimed") }))
          time.sleep(0.02)
          local t = world.tool()
          local e = math.sqrt((t.x - x) ^ 2 + (t.y - y) ^ 2 + (t.z - z) ^ 2)
          worst, sum, n = math.max(worst, e), sum + e, n + 1
        end
      end
    end
    report[#report + 1] = string.format("AIM z=%d %s mean=%.3f max=%.3f n=%d", z, way, sum / n, worst, n)
  end
end
for _, line in ipairs(report) do print(line) end
