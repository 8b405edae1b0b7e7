-- Lab Task 2.2: the vendor's FK against ours, over random configurations within the limits.
--
--   armlab run scripts/checks/vendor_fk.lua --headless --arm lite6://192.168.1.194 [--arg n=300 --arg seed=1]
--
-- Compares the controller's get_forward_kinematics with our FK by standard DH, by PoX, by the
-- firmware's own DH list chained by our code, and by the arm's kinematic calibration
-- (register 8). Reports mean, median, p95 and max of the position (mm) and orientation (deg)
-- errors, looks for the patterns the lab asks about (a constant offset, an error that grows
-- with one joint), and writes every sample to vendor_fk.csv and the summary to
-- vendor_fk_summary.json under the data directory. In the simulator there is no vendor solver,
-- and it says so.
local M = {}

local function f32(x) return (string.unpack("f", string.pack("f", x))) end

local fkstats = require("fkstats")
local summary, hints = fkstats.summary, fkstats.hints

function M.run(ctx)
  local n = tonumber(ctx.args.n or "300")
  math.randomseed(tonumber(ctx.args.seed or "1"))
  local probe, why = arm.vendor_fk(arm.joints())
  if not probe then
    log.warn("no vendor solver: " .. why .. "; run against a Lite 6 or `armlab fake-lite6` with --arm lite6://…")
    data.save("vendor_fk_summary", { vendor = false, reason = why })
    return
  end
  local methods = { "dh", "pox" }
  local firmware = arm.firmware_dh()
  if firmware then methods[#methods + 1] = "firmware" end
  local calibration = arm.calibration()
  if calibration then methods[#methods + 1] = "calibration" end
  local ours = {
    dh = function(q) return kin.fk_dh(q, { flange = true }) end,
    pox = function(q) return kin.fk_pox(q, { flange = true }) end,
    firmware = function(q) return kin.fk_firmware(q, firmware, { flange = true }) end,
    calibration = function(q) return kin.fk_urdf(q, { origins = calibration, flange = true }) end,
  }
  local header = {}
  for j = 1, #config.robot.joints do header[#header + 1] = "q" .. j end
  for _, k in ipairs({ "x", "y", "z" }) do header[#header + 1] = "vendor_" .. k end
  for _, m in ipairs(methods) do
    header[#header + 1] = m .. "_position_mm"
    header[#header + 1] = m .. "_orientation_deg"
  end
  local rows, pos, rot, joints = { header }, {}, {}, {}
  for _, m in ipairs(methods) do pos[m], rot[m] = {}, {} end
  for j = 1, #config.robot.joints do joints[j] = {} end
  local samples = 0
  for i = 1, n do
    local q = {}
    for j, lim in ipairs(config.robot.limits) do q[j] = f32(lim.min + (lim.max - lim.min) * math.random()) end
    local v = arm.vendor_fk(q)
    if v then
      samples = samples + 1
      local row = {}
      for j, x in ipairs(q) do row[#row + 1] = string.format("%.7f", x); joints[j][samples] = x end
      for _, x in ipairs({ v.x, v.y, v.z }) do row[#row + 1] = string.format("%.4f", x) end
      for _, m in ipairs(methods) do
        local p = ours[m](q)
        local dp, dr = kin.distance(v, p), math.deg(kin.rotation_error(v, p))
        pos[m][samples], rot[m][samples] = dp, dr
        row[#row + 1] = string.format("%.6f", dp)
        row[#row + 1] = string.format("%.6f", dr)
      end
      rows[#rows + 1] = row
    end
    if i % 20 == 0 then time.sleep(0) end -- stay within the watchdog
  end
  local report = { vendor = true, samples = samples }
  for _, m in ipairs(methods) do
    local sp, sr = summary(pos[m]), summary(rot[m])
    report[m] = { position_mm = sp, orientation_deg = sr, hints = hints(pos[m], joints) }
    log.info(string.format("%-11s position mm: mean %.4f median %.4f p95 %.4f max %.4f | orientation deg: mean %.4f max %.4f",
      m, sp.mean, sp.median, sp.p95, sp.max, sr.mean, sr.max))
    for _, h in ipairs(report[m].hints) do log.info("  " .. m .. ": " .. h) end
  end
  data.save_csv("vendor_fk.csv", rows)
  data.save("vendor_fk_summary", report)
end

return M
