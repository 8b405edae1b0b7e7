-- armlab prelude: the waiting half of the API and the task driver, run once in every fresh
-- Lua state before the user's script. Rust primitives (names starting with `_`) start an
-- action and say what to wait for; these wrappers yield to the runtime until it is done, so
-- the dashboard stays live and a stop always works.
local yield = coroutine.yield
local error, type = error, type

-- An aborted task (e-stop, reload, watchdog) must not be able to catch its end: these pass
-- the abort on as soon as the protected call returns, whatever it caught.
local aborted = __armlab_aborted
__armlab_aborted = nil
local raw_pcall, raw_xpcall, raw_resume = pcall, xpcall, coroutine.resume
local function passed(...)
  local why = aborted()
  if why then error(why, 0) end
  return ...
end
function pcall(f, ...) return passed(raw_pcall(f, ...)) end
-- Lua runs a message handler with the debug hook off when the error came from the hook: once
-- the task is aborted the script's handler is not called at all (it could loop unwatched).
function xpcall(f, handler, ...)
  local function guarded(e)
    if aborted() then return e end
    return handler(e)
  end
  return passed(raw_xpcall(f, guarded, ...))
end
-- The task's own coroutine is resumed by armlab alone, when what it waits for is done: resumed
-- from a key handler, a waiting call would return while the arm still moves.
local task_threads = setmetatable({}, { __mode = "k" })
local raw_close = coroutine.close
local function not_the_task(co, what)
  if task_threads[co] then
    error(what .. ": this is the task's own coroutine, which only armlab resumes (when the motion or wait it is in is done); set a flag and let the task act on it", 3)
  end
end
function coroutine.resume(co, ...)
  not_the_task(co, "coroutine.resume")
  return passed(raw_resume(co, ...))
end
function coroutine.close(co)
  not_the_task(co, "coroutine.close")
  return raw_close(co)
end
local pcall = pcall
-- Finalizers run with the debug hook off, so an endless __gc could never be stopped: scripts
-- may not set them.
local raw_setmetatable, rawget = setmetatable, rawget
function setmetatable(t, mt)
  if type(mt) == "table" and rawget(mt, "__gc") ~= nil then
    error("setmetatable: __gc finalizers are not allowed in armlab scripts (they run where the watchdog cannot stop them); close resources explicitly or with a <close> variable", 2)
  end
  return raw_setmetatable(t, mt)
end

-- Misuse raises at the caller's line (level 3: waited, the API wrapper, the caller; the
-- wrappers avoid tail calls so that the levels hold); expected failures return nil, err.
local function waited(ok, err, kind)
  if not ok then
    if kind == "expected" then return nil, err end
    error(err, 3)
  end
  return yield()
end

function arm.move_j(q, opts) local a, b = waited(arm._move_j(q, opts)); return a, b end
function arm.move_to(pose, opts) local a, b = waited(arm._move_to(pose, opts)); return a, b end
function arm.move_line(pose, opts) local a, b = waited(arm._move_line(pose, opts)); return a, b end
function arm.gripper(cmd) local a, b = waited(arm._gripper(cmd)); return a, b end
function arm.open_gripper() local a, b = waited(arm._gripper("open")); return a, b end
function arm.close_gripper() local a, b = waited(arm._gripper("close")); return a, b end
function arm.home(opts) local a, b = waited(arm._move_j(config.robot.poses.home, opts)); return a, b end
function time.sleep(seconds) local a, b = waited(time._sleep(seconds)); return a, b end

-- Camera calls wait for a fresh frame from the camera thread (cam._capture), then read it.
local function captured(opts)
  local ok, err = cam._capture(opts)
  if not ok then return nil, err end
  return yield()
end
function cam.frame(opts)
  local ok, err = captured(opts)
  if not ok then return nil, err end
  local t, e = cam._frame()
  return t, e
end
-- Calls that read a fresh frame: the frame first, then the Rust half reads it.
local function on_fresh_frame(read)
  return function()
    local ok, err = captured()
    if not ok then return nil, err end
    local a, b = read()
    return a, b
  end
end
calib.from_tags = on_fresh_frame(calib._from_tags)
calib.fit_depth = on_fresh_frame(calib._fit_depth)
calib.colours = on_fresh_frame(calib._colours)
-- Heavy calls (a block detection, a corner search, a fit, a figure): the Rust half starts the
-- work on a thread of its own or says why not; the task waits for it (after a fresh frame, for
-- those that look), and the Rust half turns what the job gave into the call's results.
-- A heavy call's own options may say how many frames to fuse (vision.blocks{frames = 5}).
local function frame_opts(opts)
  if type(opts) == "table" and rawget(opts, "frames") ~= nil then
    return { frames = rawget(opts, "frames") }
  end
  return nil
end
for _, h in ipairs(__armlab_heavy) do
  local start, finish, fresh_frame = h.start, h.finish, h.fresh_frame
  _G[h.table][h.name] = function(...)
    if fresh_frame then
      local ok, err = captured(frame_opts((...)))
      if not ok then return nil, err end
    end
    local started, err = start(...)
    if not started then return nil, err end
    yield()
    local a, b = finish(...)
    return a, b
  end
end
__armlab_heavy = nil

-- Poses are built here from six numbers: a Lua table constructor is far cheaper than
-- setting twelve fields through the C API.
local function pose6(x, y, z, r, p, w)
  return { x, y, z, r, p, w, x = x, y = y, z = z, roll = r, pitch = p, yaw = w }
end
function kin.fk(q, opts) return pose6(kin._fk(q, opts)) end
function kin.fk_pox(q, opts) return pose6(kin._fk(q, opts)) end
function kin.fk_dh(q, opts) return pose6(kin._fk_dh(q, opts)) end

-- The task: run the chunk; if it returns a module with run(ctx), run setup, run and cleanup
-- (cleanup also after an error in run, then the error is passed on).
function __armlab_task(chunk, ctx)
  task_threads[coroutine.running()] = true
  local mod = chunk(ctx)
  if type(mod) ~= "table" or type(mod.run) ~= "function" then
    return mod
  end
  if type(mod.setup) == "function" then mod.setup(ctx) end
  local ok, err = pcall(mod.run, ctx)
  if type(mod.cleanup) == "function" then mod.cleanup(ctx) end
  if not ok then error(err, 0) end
  return err
end

-- A name an API table does not have is a typo (arm.move_too), not a nil to call: it is an error
-- at the student's line, with the nearest names the table has (chosen in Rust, as the linter
-- chooses them).
local did_you_mean = __armlab_did_you_mean
__armlab_did_you_mean = nil
local function strict(name, t)
  raw_setmetatable(t, {
    __index = function(_, key)
      if type(key) ~= "string" then return nil end
      local names = {}
      for k in pairs(t) do
        if type(k) == "string" and k:sub(1, 1) ~= "_" then names[#names + 1] = k end
      end
      local hint = did_you_mean(name, key, names)
      error(string.format("%s.%s does not exist%s (the book's Lua API page lists every call)",
        name, key, hint), 2)
    end,
  })
end
for _, name in ipairs({ "arm", "calib", "cam", "check", "dash", "data", "kin", "log", "time",
  "vision", "world", "volume" }) do
  local t = rawget(_G, name)
  if type(t) == "table" and getmetatable(t) == nil then strict(name, t) end
end
