-- The working volume calibrated from the arm itself (issue 17): the tagged fixture held at poses
-- over the reachable volume, the camera's view of its centre (pixel and depth) and the board's
-- tag corners, fitted jointly (calib.volume) for the camera's pose, the depth error above the
-- board and the arm's sag model, which predicts where the tool really is.
--
--   armlab run scripts/tasks/calibrate_volume.lua --headless [--arg fixture=1]
--
-- Poses: a grid over the board at three heights, two wrist angles each; those the arm cannot
-- reach are skipped with the reason. In the simulator the fixture is put in the gripper here; on
-- a real station clamp it in (tag 5, 60 mm out along the tool's x) and pass fixture=1. Saves
-- sag.json (and the refitted camera in calibration.json) in the data directory; the arm's moves,
-- kin.fk{compensated = true}, kin.compensate and cam.pixel_to_world use them.
local motion = require("motion")
local fixture = require("fixture")
local ctx = ...
local args = (ctx and ctx.args) or {}
local FIXTURE_ID, OFFSET = 5, 60

-- An empty board: the fixture goes low over all of it (in the simulator the pieces are taken off;
-- on a station, clear the board first).
world.clear()
assert(motion.clear_view())
assert(calib.from_tags())
calib.fit_depth()
local held = world.hold_tag({ id = FIXTURE_ID, size = config.workcell.tag_size, offset = { OFFSET, 0, 0 } })
if not held and not args.fixture then
  error("no fixture: clamp the tagged fixture (tag 5, 60 mm out along the tool's x) in the gripper and pass fixture=1", 0)
end

-- The poses fitted on (a grid at three heights, two wrist angles) and the targets checked on
-- after (each once by FK alone and once aimed), in mm and rad.
local FIT = { z = { 60, 150, 250 }, x = { 120, 200, 280, 360 }, y = { -240, -80, 80, 240 }, pitch = { 0, 0.35 } }
local CHECK = { z = { 50, 250 }, x = { 160, 240, 320, 400 }, y = { -160, 0, 160 } }

-- Progress on the dashboard: the moves done of all of them and about how long is left, from
-- the pace so far (station time: at --speed 2 the wait is half of it).
local total = #FIT.z * #FIT.x * #FIT.y * #FIT.pitch + #CHECK.z * #CHECK.x * #CHECK.y * 2
local done, started = 0, time.now()
local function progress(what)
  done = done + 1
  local left = (time.now() - started) / done * (total - done)
  dash.set("progress", string.format("%d/%d moves, %.0f s left", done, total, left))
  dash.set("step", what)
end
dash.set("progress", string.format("0/%d moves", total))

local poses, skipped, unseen = {}, {}, 0
for _, z in ipairs(FIT.z) do
  for _, x in ipairs(FIT.x) do
    time.sleep(0) -- a row of IK at a time, within the watchdog's budget
    for _, y in ipairs(FIT.y) do
      for _, pitch in ipairs(FIT.pitch) do
        progress("measuring the fixture")
        -- The tool down (tilted by `pitch`), yaw 0: the fixture's centre is OFFSET mm along x.
        local target = { x = x - OFFSET, y = y, z = z, roll = math.pi, pitch = pitch, yaw = 0 }
        local sols, why = kin.ik(target, { seed = arm.joints() })
        if not sols then
          skipped[#skipped + 1] = string.format("(%d, %d, %d) pitch %.2f: %s", x, y, z, pitch, why)
        elseif arm.move_j(sols[1]) then
          local view = fixture.observe(FIXTURE_ID)
          if view then
            view.q = arm.joints()
            poses[#poses + 1] = view
          else
            unseen = unseen + 1
          end
        end
      end
    end
  end
end
log.info(string.format("%d poses measured, %d unreachable, %d with the tag not seen", #poses, #skipped, unseen))
for _, s in ipairs(skipped) do log.debug("skipped " .. s) end
local fit, err = calib.volume(poses, { point = { OFFSET, 0, 0 } })
if not fit and err.fit then
  -- Fitted and in use, but not on disk (a full disk): say so, and go on with the fit.
  log.warn(err)
  fit = err.fit
elseif not fit then
  error("the sag fit failed: " .. err, 0)
end
log.info(string.format("sag fit over %d poses: FK alone %.2f mm rms (%.2f max); fitted %.2f mm rms (%.2f max); left-out %.2f mm rms",
  fit.poses, fit.before_rms_mm, fit.before_max_mm, fit.rms_mm, fit.max_mm, fit.leave_out_rms_mm))
log.info(string.format("fitted with it: the camera moved %.2f mm and %.2f mrad from the tags' solve (board corners %.2f px, fixture %.2f px, depth %.2f mm rms); depth above the board reads %.2f mm per 100 mm of height %s",
  fit.camera_shift_mm, fit.camera_turn_mrad, fit.board_rms_px, fit.fixture_rms_px, fit.depth_rms_mm,
  math.abs(fit.depth_scale) * 100, fit.depth_scale > 0 and "too near" or "too far"))
local function list(v, fmt)
  local out = {}
  for i, x in ipairs(v) do out[i] = string.format(fmt, x) end
  return table.concat(out, ", ")
end
log.info("offsets (mrad): " .. list((function() local t = {} for i, o in ipairs(fit.offsets) do t[i] = o * 1000 end return t end)(), "%.3f"))
log.info("compliance (mrad per N·m): " .. list((function() local t = {} for i, c in ipairs(fit.compliance) do t[i] = c * 1000 end return t end)(), "%.3f"))

-- Before and after, as the camera sees it: the fixture sent to targets it was not fitted on,
-- once by FK alone (compensated = false) and once aimed with the fit; the error between where
-- it was sent and where it is seen, against the reach; a figure of both (sag_before_after.png).
local reach, before, after = {}, {}, {}
local function stats(v)
  local sum, worst = 0, 0
  for _, e in ipairs(v) do sum, worst = sum + e, math.max(worst, e) end
  return sum / math.max(#v, 1), worst
end
for _, z in ipairs(CHECK.z) do
  for _, x in ipairs(CHECK.x) do
    time.sleep(0)
    for _, y in ipairs(CHECK.y) do
      local target = { x = x - OFFSET, y = y, z = z, roll = math.pi, pitch = 0, yaw = 0 }
      if kin.ik(target) then
        local errs = {}
        for _, aimed in ipairs({ false, true }) do
          progress("checking the fit")
          if arm.move_to(target, { compensated = aimed }) then
            local wx, wy, wz = fixture.seen(FIXTURE_ID)
            if wx then errs[#errs + 1] = math.sqrt((wx - x) ^ 2 + (wy - y) ^ 2 + (wz - z) ^ 2) end
          end
        end
        if #errs == 2 then
          reach[#reach + 1] = math.sqrt(x ^ 2 + y ^ 2)
          before[#before + 1], after[#after + 1] = errs[1], errs[2]
        end
      end
    end
  end
end
world.drop_tag()
assert(motion.clear_view())
local bm, bx = stats(before)
local am, ax = stats(after)
log.info(string.format("check on %d targets (z 50 and 250), as the camera sees the fixture: FK alone %.2f mean / %.2f max mm, aimed %.2f / %.2f mm",
  #before, bm, bx, am, ax))
local drawn, derr = check.figure("scatter", "sag_before_after.png", {
  title = "Where the fixture was sent against where the camera sees it", y_label = "error (mm)",
  panels = { { label = "reach (mm), FK alone", x = reach, y = before }, { label = "reach (mm), aimed with the fit", x = reach, y = after } } })
if not drawn then log.warn("sag_before_after.png not drawn: " .. tostring(derr)) end
