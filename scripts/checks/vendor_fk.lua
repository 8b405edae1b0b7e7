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

local function summary(v)
  local s = {}
  for i, x in ipairs(v) do s[i] = x end
  table.sort(s)
  local n, sum = #s, 0
  for _, x in ipairs(s) do sum = sum + x end
  local median = (n % 2 == 1) and s[(n + 1) // 2] or 0.5 * (s[n // 2] + s[n // 2 + 1])
  local p95 = s[math.max(1, math.ceil(0.95 * n))]
  return { n = n, mean = sum / n, median = median, p95 = p95, max = s[n] }
end

local function correlation(x, y)
  local n = #x
  local mx, my = 0, 0
  for i = 1, n do mx, my = mx + x[i] / n, my + y[i] / n end
  local sxy, sxx, syy = 0, 0, 0
  for i = 1, n do
    local dx, dy = x[i] - mx, y[i] - my
    sxy, sxx, syy = sxy + dx * dy, sxx + dx * dx, syy + dy * dy
  end
  if sxx == 0 or syy == 0 then return 0 end
  return sxy / math.sqrt(sxx * syy)
end

-- What the errors look like, in the words of the lab's table of symptoms.
local function hints(errors, joints)
  local s = summary(errors)
  local out = {}
  if s.max < 1e-3 then
    out[#out + 1] = "agrees to under a micrometre: same kinematics"
    return out
  end
  local mean, var = s.mean, 0
  for _, e in ipairs(errors) do var = var + (e - mean) ^ 2 / #errors end
  if math.sqrt(var) < 0.1 * mean then
    out[#out + 1] = string.format("nearly constant (%.2f mm): an offset, e.g. the tool point or the base height", mean)
  end
  for j, column in ipairs(joints) do
    local c = correlation(column, errors)
    -- |cos| of a joint captures errors that depend on its angle either way.
    local absc = {}
    for i, q in ipairs(column) do absc[i] = math.abs(math.cos(q)) end
    local c2 = correlation(absc, errors)
    if math.abs(c) > 0.4 or math.abs(c2) > 0.4 then
      out[#out + 1] = string.format("depends on joint %d (r = %.2f, with |cos q%d| r = %.2f): check that row", j, c, j, c2)
    end
  end
  if #out == 0 then out[#out + 1] = "spread over the workspace: small errors in several rows (a per-arm calibration)" end
  return out
end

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
