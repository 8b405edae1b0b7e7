//! The dashboard: whole-screen snapshots at 80×24 and 160×48, keys against a live simulated
//! station, attaching from another "terminal", and the real terminal through tmux.

use crate::common;

use armlab::arm::sim::SimArm;
use armlab::kin::load::load_robot;
use armlab::runtime::log_book::{Level, LogLine};
use armlab::runtime::snapshot::{JointView, Snapshot};
use armlab::runtime::{Runtime, RuntimeOptions, TaskStatus};
use armlab::tui::attach::{AttachClient, AttachServer};
use armlab::tui::input::{Command, apply_local, map_key};
use armlab::tui::{UiState, draw};
use crossterm::event::{KeyCode, KeyEvent, KeyModifiers};
use ratatui::Terminal;
use ratatui::backend::TestBackend;
use std::path::Path;
use std::sync::Arc;
use std::time::{Duration, Instant};

fn base() -> Snapshot {
    let m = load_robot("lite6").unwrap();
    let home = m.pose("home").unwrap();
    let joints = m
        .joint_names()
        .iter()
        .zip(m.limits())
        .zip(home.iter())
        .map(|((name, l), &q)| JointView {
            name: name.clone(),
            q,
            min: l.min,
            max: l.max,
        })
        .collect();
    let pose = m
        .fk(
            armlab::kin::FkMethod::Pox,
            &home,
            armlab::kin::EndPoint::Tool,
        )
        .unwrap()
        .pose()
        .to_array();
    Snapshot {
        t: 12.5,
        backend: "sim lite6".into(),
        robot: "lite6".into(),
        mode: "position".into(),
        moving: false,
        fault: None,
        stop_alarm: None,
        below_board_to: None,
        gripper: "open".into(),
        speed: 0.2 * std::f64::consts::PI,
        joints,
        pose,
        vendor_pose: None,
        compensated_pose: None,
        script: "scripts/tasks/teach_repeat.lua".into(),
        status: "loaded".into(),
        status_detail: None,
        generation: 1,
        last_error: None,
        changed_on_disk: false,
        script_keys: vec![],
        script_values: vec![],
        camera: None,
        blocks: vec![],
        preview: None,
        log: vec![
            LogLine {
                t: 0.0,
                level: Level::Info,
                source: "runtime".into(),
                text: "task started (version 1)".into(),
            },
            LogLine {
                t: 0.01,
                level: Level::Info,
                source: "teach_repeat.lua:61".into(),
                text: "cycle 1 of 5 done".into(),
            },
        ],
        station: "/home/student/station".into(),
        grid_mm: 50.0,
    }
}

fn screen(snap: &Snapshot, ui: &UiState, w: u16, h: u16) -> String {
    let mut t = Terminal::new(TestBackend::new(w, h)).unwrap();
    t.draw(|f| draw(f, snap, ui)).unwrap();
    let buf = t.backend().buffer().clone();
    let mut out = String::new();
    for y in 0..h {
        for x in 0..w {
            out.push_str(buf[(x, y)].symbol());
        }
        out.push('\n');
    }
    out
}

fn states() -> Vec<(&'static str, Snapshot, UiState)> {
    let idle = base();
    let mut moving = base();
    moving.moving = true;
    moving.status = "running".into();
    moving.joints[0].q = 0.8;
    moving.script_keys = vec![
        ("w".into(), "record waypoint".into()),
        ("s".into(), "save and finish".into()),
    ];
    moving.script_values = vec![("waypoints".into(), "2".into())];
    let mut failed = base();
    failed.status = "failed".into();
    // Paths under the station folder are shown relative to it.
    failed.last_error = Some("/home/student/station/scripts/tasks/pick.lua:42: rejected by the safety layer: target: the tool point would be at z = -12.0 mm, below the board (z ≥ 0 mm)".into());
    failed.log.push(LogLine {
        t: 3.2,
        level: Level::Error,
        source: "runtime".into(),
        text: "task failed: /home/student/station/scripts/tasks/pick.lua:42: rejected by the safety layer: target: the tool point would be at z = -12.0 mm, below the board (z ≥ 0 mm)".into(),
    });
    let mut near = base();
    near.joints[4].q = 2.15; // 0.8° inside J5's 124° limit
    near.joints[2].q = 0.05; // 6.3° above J3's −3.5° limit
    near.changed_on_disk = true;
    near.generation = 3;
    let ui = UiState::default();
    let confirm = UiState {
        confirm_quit: true,
        ..UiState::default()
    };
    // A camera frame (a gradient with a red square) in the half-block preview.
    let mut camera = base();
    let (w, h) = (96usize, 54usize);
    let mut rgb = vec![0u8; w * h * 3];
    for y in 0..h {
        for x in 0..w {
            let i = (y * w + x) * 3;
            let red = (40..56).contains(&x) && (20..34).contains(&y);
            rgb[i] = if red { 230 } else { (x * 255 / w) as u8 };
            rgb[i + 1] = if red { 30 } else { (y * 255 / h) as u8 };
            rgb[i + 2] = if red { 30 } else { 128 };
        }
    }
    camera.preview = Some(armlab::runtime::snapshot::Preview {
        width: w,
        height: h,
        rgb,
    });
    let preview_ui = UiState {
        preview: true,
        ..UiState::default()
    };
    // Two blocks seen; the dashboard's pick-and-place puts the red one onto the blue one.
    let mut blocks = base();
    blocks.blocks = vec![
        armlab::runtime::snapshot::BlockView {
            colour: "red".into(),
            size: "large".into(),
            xyz: [250.3, -101.2, 38.1],
            yaw: 0.35,
            side: 38.2,
            grabbable: true,
            why: None,
        },
        armlab::runtime::snapshot::BlockView {
            colour: "blue".into(),
            size: "small".into(),
            xyz: [300.8, 99.6, 25.3],
            yaw: 1.1,
            side: 25.1,
            grabbable: true,
            why: None,
        },
    ];
    // The blocks view (Tab twice at 80×24): a block that cannot be taken says why.
    let mut crowded = blocks.clone();
    crowded.blocks[1].grabbable = false;
    crowded.blocks[1].why = Some(
        "a green piece 32 mm away stands where the open jaws must go (keep 45 mm clear)".into(),
    );
    let blocks_view = UiState {
        view: armlab::tui::View::Blocks,
        ..UiState::default()
    };
    // The script view (Tab once): every value and key of a running teach-and-repeat, whole.
    let mut teaching = moving.clone();
    teaching.script_keys = vec![
        ("g".into(), "gripper open/closed".into()),
        ("w".into(), "record waypoint".into()),
        ("s".into(), "save and finish".into()),
    ];
    teaching.script_values = vec![
        ("gripper to record".into(), "closed".into()),
        ("waypoints".into(), "2".into()),
    ];
    let script_view = UiState {
        view: armlab::tui::View::Script,
        ..UiState::default()
    };
    // The error, once dismissed (⏎), leaves the log in view.
    let dismissed = UiState {
        dismissed_error: failed.last_error.clone(),
        ..UiState::default()
    };
    let placing = UiState {
        pick: Some(armlab::tui::PickUi {
            choosing_block: false,
            block: 0,
            cell: [275.0, -125.0],
            onto: Some(1),
        }),
        ..UiState::default()
    };
    vec![
        ("pick_onto_block", blocks, placing),
        ("camera_preview", camera, preview_ui),
        ("idle", idle, ui.clone()),
        (
            "moving",
            moving.clone(),
            UiState {
                selected_joint: 2,
                ..ui.clone()
            },
        ),
        ("failed", failed.clone(), ui.clone()),
        ("failed_dismissed", failed, dismissed),
        ("blocks_view", crowded, blocks_view),
        ("script_view", teaching, script_view),
        ("near_limit", near, ui.clone()),
        (
            "below_board",
            Snapshot {
                below_board_to: Some(-100.0),
                ..base()
            },
            ui,
        ),
        ("confirm_quit", moving.clone(), confirm),
        // `?`: every key of the mode, the station's and the running script's.
        (
            "keys_overlay",
            moving,
            UiState {
                keys_help: true,
                ..UiState::default()
            },
        ),
    ]
}

/// One state per mode the station can be in, each with the keys that mode needs in view.
fn modes() -> Vec<(&'static str, Snapshot, UiState)> {
    // Recording a teach-and-repeat: the arm limp, the script's own keys, how to move it.
    let mut teach = base();
    teach.mode = "teach".into();
    teach.status = "running".into();
    teach.script_keys = vec![
        ("g".into(), "gripper state to record (open/closed)".into()),
        ("w".into(), "waypoint: record the arm as it is".into()),
        ("x".into(), "replay what was taught (saves it first)".into()),
        ("s".into(), "save and finish".into()),
    ];
    teach.log.push(LogLine {
        t: 0.02,
        level: Level::Info,
        source: "teach_repeat.lua:61".into(),
        text: "teach mode: move the arm (simulator: ↑↓ choose a joint, ←→ move it; a real arm: by hand), g gripper state, w record a waypoint, x replay, s save and finish, q quit".into(),
    });
    let mut blocks = base();
    blocks.blocks = vec![armlab::runtime::snapshot::BlockView {
        colour: "green".into(),
        size: "large".into(),
        xyz: [250.3, -101.2, 38.1],
        yaw: 0.35,
        side: 38.2,
        grabbable: true,
        why: None,
    }];
    let choosing = UiState {
        pick: Some(armlab::tui::PickUi {
            choosing_block: true,
            block: 0,
            cell: [250.0, -100.0],
            onto: None,
        }),
        ..UiState::default()
    };
    let mut keys_teach = teach.clone();
    keys_teach.status = "running".into();
    vec![
        ("teach_record", teach, UiState::default()),
        (
            "teach_record_keys",
            keys_teach,
            UiState {
                keys_help: true,
                ..UiState::default()
            },
        ),
        ("pick_choose_block", blocks, choosing),
        (
            "replay",
            base(),
            UiState {
                replay: true,
                ..UiState::default()
            },
        ),
        (
            "watching",
            base(),
            UiState {
                watch_only: true,
                ..UiState::default()
            },
        ),
    ]
}

#[test]
fn snapshots_80x24_and_160x48() {
    for (name, snap, ui) in states().into_iter().chain(modes()) {
        insta::assert_snapshot!(format!("{name}_80x24"), screen(&snap, &ui, 80, 24));
        insta::assert_snapshot!(format!("{name}_160x48"), screen(&snap, &ui, 160, 48));
    }
}

fn key(c: KeyCode) -> KeyEvent {
    KeyEvent::new(c, KeyModifiers::NONE)
}

fn write(dir: &Path, name: &str, text: &str) -> std::path::PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

fn station(script: &Path) -> Runtime {
    let m = Arc::new(load_robot("lite6").unwrap());
    let home = m.pose("home").unwrap();
    let mut opts = RuntimeOptions::new(script);
    opts.watch = false;
    opts.data_dir = script.parent().unwrap().join("data");
    Runtime::new(opts, Box::new(SimArm::new(m.clone(), home)), m).unwrap()
}

/// Presses `k` on a dashboard showing `rt`, as the terminal loop does.
fn press(rt: &mut Runtime, ui: &mut UiState, k: KeyEvent) {
    let snap = rt.snapshot();
    if let Some(cmd) = map_key(k, &snap, ui).and_then(|c| apply_local(c, &snap, ui)) {
        match cmd {
            Command::Station(a) => rt.apply(a),
            other => panic!("unexpected {other:?}"),
        }
    }
}

#[test]
fn space_stops_a_moving_arm_within_one_tick() {
    let dir = tempfile::tempdir().unwrap();
    let script = write(
        dir.path(),
        "move.lua",
        "arm.move_j({2.0, 0.3, 0.8, 0, 0.4, 0}, {speed = 0.3})\n",
    );
    let mut rt = station(&script);
    let mut ui = UiState::default();
    rt.start();
    for _ in 0..50 {
        rt.step();
    }
    assert!(rt.snapshot().moving);
    press(&mut rt, &mut ui, key(KeyCode::Char(' ')));
    let held = rt.snapshot();
    assert!(!held.moving, "stopped at once");
    rt.step();
    let after = rt.snapshot();
    assert_eq!(after.mode, "stopped");
    assert_eq!(after.joints, held.joints, "and it stays put");
    assert_eq!(after.status, "stopped");
}

#[test]
fn r_restarts_a_reloaded_task_and_keys_reach_the_script() {
    let dir = tempfile::tempdir().unwrap();
    let script = write(dir.path(), "task.lua", "log.info('v1')\n");
    let mut rt = station(&script);
    rt.start();
    assert_eq!(rt.run_until_done(5.0, |_| {}), TaskStatus::Finished);
    std::fs::write(&script, "local n = 0\ndash.key('x', 'count', function() n = n + 1; dash.set('n', n) end)\nwhile n < 2 do time.sleep(0.05) end\nlog.info('v2 counted', n)\n").unwrap();
    rt.reload();
    assert_eq!(rt.generation(), 2);
    assert!(rt.snapshot().changed_on_disk);
    let mut ui = UiState::default();
    press(&mut rt, &mut ui, key(KeyCode::Char('r')));
    assert_eq!(rt.status(), &TaskStatus::Running);
    for _ in 0..5 {
        rt.step();
    }
    let snap = rt.snapshot();
    assert!(!snap.changed_on_disk);
    assert_eq!(
        snap.script_keys,
        vec![("x".to_string(), "count".to_string())]
    );
    press(&mut rt, &mut ui, key(KeyCode::Char('x')));
    press(&mut rt, &mut ui, key(KeyCode::Char('x')));
    assert_eq!(
        rt.snapshot().script_values,
        vec![("n".to_string(), "2".to_string())]
    );
    assert_eq!(rt.run_until_done(5.0, |_| {}), TaskStatus::Finished);
    assert!(rt.snapshot().log.iter().any(|l| l.text == "v2 counted 2"));
}

#[test]
fn jog_keys_move_the_selected_joint_by_hand_in_teach_mode() {
    let dir = tempfile::tempdir().unwrap();
    let script = write(dir.path(), "idle.lua", "log.info('idle')\n");
    let mut rt = station(&script);
    rt.start();
    rt.run_until_done(5.0, |_| {});
    let mut ui = UiState::default();
    press(&mut rt, &mut ui, key(KeyCode::Char('t')));
    assert_eq!(rt.snapshot().mode, "teach");
    press(&mut rt, &mut ui, key(KeyCode::Down));
    let before = rt.snapshot().joints[1].q;
    press(&mut rt, &mut ui, key(KeyCode::Right));
    press(&mut rt, &mut ui, key(KeyCode::Right));
    let after = rt.snapshot().joints[1].q;
    assert!((after - before - 2.0 * armlab::tui::input::JOG_STEP).abs() < 1e-12);
    // Out of its limits the hand is refused by the safety layer, and the log says why.
    for _ in 0..200 {
        press(&mut rt, &mut ui, key(KeyCode::Right));
    }
    let snap = rt.snapshot();
    assert!(snap.joints[1].q <= snap.joints[1].max);
    assert!(
        snap.log
            .iter()
            .any(|l| l.text.contains("outside its limits"))
    );
}

#[test]
fn pick_and_place_keys_choose_a_block_then_a_cell() {
    let (_, snap, _) = states()
        .into_iter()
        .find(|(n, _, _)| *n == "pick_onto_block")
        .unwrap();
    let mut ui = UiState::default();
    let mut out = Vec::new();
    for k in [
        KeyCode::Char('g'),
        KeyCode::Down, // the blue block
        KeyCode::Enter,
        KeyCode::Up,   // one cell further out: +x
        KeyCode::Left, // one cell to +y
        KeyCode::Enter,
    ] {
        if let Some(cmd) = map_key(key(k), &snap, &ui)
            && let Some(rest) = apply_local(cmd, &snap, &mut ui)
        {
            out.push(rest);
        }
    }
    let Some(Command::Station(armlab::runtime::Action::PickPlace { block, to })) = out.pop() else {
        panic!("{out:?}");
    };
    assert_eq!(block.colour, "blue");
    // The blue block is in the cell centred at (325, 75); one up and one left.
    assert_eq!(to, [375.0, 125.0, 0.0]);
    assert!(ui.pick.is_none(), "done");
    // Space still stops in pick mode; Esc leaves it.
    ui.pick = Some(armlab::tui::PickUi {
        choosing_block: true,
        block: 0,
        cell: [0.0, 0.0],
        onto: None,
    });
    assert_eq!(
        map_key(key(KeyCode::Char(' ')), &snap, &ui),
        Some(Command::Station(armlab::runtime::Action::Estop))
    );
    let esc = map_key(key(KeyCode::Esc), &snap, &ui).unwrap();
    assert_eq!(apply_local(esc, &snap, &mut ui), None);
    assert!(ui.pick.is_none());
}

#[test]
fn quit_asks_first_while_busy() {
    let mut snap = base();
    snap.moving = true;
    let mut ui = UiState::default();
    let cmd = map_key(key(KeyCode::Char('q')), &snap, &ui).unwrap();
    assert_eq!(apply_local(cmd, &snap, &mut ui), None);
    assert!(ui.confirm_quit);
    let cmd = map_key(key(KeyCode::Char('y')), &snap, &ui).unwrap();
    assert_eq!(apply_local(cmd, &snap, &mut ui), Some(Command::QuitNow));
    let idle = base();
    let mut ui = UiState::default();
    let cmd = map_key(key(KeyCode::Char('q')), &idle, &ui).unwrap();
    assert_eq!(apply_local(cmd, &idle, &mut ui), Some(Command::Quit));
}

#[test]
fn attach_watchers_watch_and_control_clients_stop() {
    let dir = tempfile::tempdir().unwrap();
    let script = write(
        dir.path(),
        "long.lua",
        "arm.move_j({2.5, 0.3, 0.8, 0, 0.4, 0}, {speed = 0.2})\n",
    );
    let mut rt = station(&script);
    let data = dir.path().join("data");
    let server = AttachServer::start(&data, rt.sender()).unwrap();
    let mode = std::fs::metadata(server.path()).unwrap();
    use std::os::unix::fs::PermissionsExt;
    assert_eq!(mode.permissions().mode() & 0o777, 0o600);
    // A second station on the same data directory is refused.
    assert!(AttachServer::start(&data, rt.sender()).is_err());
    rt.start();
    let mut watcher = AttachClient::connect(&data, false).unwrap();
    let mut second = AttachClient::connect(&data, false).unwrap();
    let mut control = AttachClient::connect(&data, true).unwrap();
    let t0 = Instant::now();
    let mut got = None;
    while got.is_none() && t0.elapsed() < Duration::from_secs(5) {
        rt.step();
        server.publish(&rt.snapshot());
        got = watcher.wait(Duration::from_millis(5)).unwrap();
    }
    let snap = got.expect("the watcher receives the state");
    assert_eq!(snap.robot, "lite6");
    assert!(
        second.wait(Duration::from_secs(2)).unwrap().is_some(),
        "several watchers at once"
    );
    // A watcher's e-stop is ignored.
    watcher.send(&armlab::runtime::Action::Estop).unwrap();
    second.send(&armlab::runtime::Action::Estop).unwrap();
    let t1 = Instant::now();
    while t1.elapsed() < Duration::from_millis(300) {
        rt.step();
        std::thread::sleep(Duration::from_millis(2));
    }
    assert!(rt.snapshot().moving, "watchers cannot stop the arm");
    // Dropping a watcher does not affect the station.
    drop(second);
    // The control client's e-stop stops it.
    control.send(&armlab::runtime::Action::Estop).unwrap();
    let t2 = Instant::now();
    while rt.snapshot().moving {
        assert!(
            t2.elapsed() < Duration::from_secs(5),
            "the control e-stop did not arrive"
        );
        rt.step();
        std::thread::sleep(Duration::from_millis(1));
    }
    assert_eq!(rt.snapshot().mode, "stopped");
    assert!(matches!(rt.status(), TaskStatus::Stopped(_)));
    drop(watcher);
    drop(control);
    let path = server.path().to_path_buf();
    drop(server);
    assert!(!path.exists(), "the socket is removed on exit");
}

/// Runs `armlab run` in a real terminal (tmux), presses keys, reads the screen.
#[test]
fn real_terminal_through_tmux() {
    if !common::Tmux::available() {
        eprintln!("SKIPPED: tmux is not installed (CI installs it)");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let script = write(
        dir.path(),
        "long.lua",
        "log.info('on its way')\narm.move_j({2.5, 0.3, 0.8, 0, 0.4, 0}, {speed = 0.2})\n",
    );
    // A calibrated station (else the volume calibration comes first, on this dashboard).
    std::fs::create_dir_all(dir.path().join("data")).unwrap();
    std::fs::copy(common::fitted_sag(), dir.path().join("data/sag.json")).unwrap();
    let cmd = format!(
        "{} run {} --data {}",
        env!("CARGO_BIN_EXE_armlab"),
        script.display(),
        dir.path().join("data").display()
    );
    let term = common::Tmux::start(dir.path(), "armlab-test", &cmd, 80, 24);
    // The log line, drawn below the panels (the Arm panel's "moving" comes first).
    term.wait_for("on its way", 10);
    let screen = term.wait_for("STOP", 10);
    assert!(
        screen.contains("Arm") && screen.contains("Shoulder") && screen.contains("STOP"),
        "{screen}"
    );
    assert!(screen.contains("running"), "{screen}");
    term.send(" ");
    let screen = term.wait_for("e-stop key", 10);
    assert!(screen.contains("stopped"), "{screen}");
    term.send("q");
    let t0 = Instant::now();
    while term.alive() {
        assert!(t0.elapsed() < Duration::from_secs(5), "q did not quit");
        std::thread::sleep(Duration::from_millis(50));
    }
}

#[test]
fn joints_near_a_limit_are_coloured() {
    let (_, snap, ui) = states().into_iter().find(|s| s.0 == "near_limit").unwrap();
    let mut t = Terminal::new(TestBackend::new(80, 24)).unwrap();
    t.draw(|f| draw(f, &snap, &ui)).unwrap();
    let buf = t.backend().buffer().clone();
    let colour_of = |name: &str| {
        for y in 0..24 {
            let row: String = (0..80).map(|x| buf[(x, y)].symbol().to_string()).collect();
            if let Some(i) = row.find(name) {
                // The angle sits 10 columns after the name starts.
                let col = row[..i].chars().count() as u16 + 10;
                return buf[(col, y)].fg;
            }
        }
        panic!("{name} not on screen");
    };
    use ratatui::style::Color;
    assert_eq!(colour_of("W.Pitch"), Color::Red, "0.8° from its limit");
    assert_eq!(colour_of("Elbow"), Color::Yellow, "6.3° from its limit");
    assert_eq!(colour_of("Base"), Color::Green);
}

#[test]
fn camera_preview_uses_256_colour_half_blocks() {
    let (_, snap, ui) = states()
        .into_iter()
        .find(|s| s.0 == "camera_preview")
        .unwrap();
    let mut t = Terminal::new(TestBackend::new(80, 24)).unwrap();
    t.draw(|f| draw(f, &snap, &ui)).unwrap();
    let buf = t.backend().buffer().clone();
    use ratatui::style::Color;
    // The red square (x 40..56, y 20..34 of 96×54) lands in the middle of the preview.
    let reds = (0..80u16)
        .flat_map(|x| (0..24u16).map(move |y| (x, y)))
        .filter(|&(x, y)| buf[(x, y)].symbol() == "▀" && buf[(x, y)].fg == Color::Indexed(203))
        .count();
    assert!(reds > 10, "red cells: {reds}");
    // Toggling with v.
    let mut ui = UiState::default();
    let cmd = map_key(key(KeyCode::Char('v')), &snap, &ui).unwrap();
    assert_eq!(apply_local(cmd, &snap, &mut ui), None);
    assert!(ui.preview);
}

#[test]
fn a_running_tasks_keys_win_over_the_dashboards_and_a_second_q_confirms_quitting() {
    use armlab::runtime::Action;
    let mut snap = base();
    snap.script_keys = vec![("g".into(), "toggle gripper".into())];
    let ui = armlab::tui::UiState::default();
    // No task: g is the dashboard's pick-and-place.
    snap.status = "loaded".into();
    assert_eq!(
        map_key(key(KeyCode::Char('g')), &snap, &ui),
        Some(Command::PickStart)
    );
    // A running task registered g: it is the task's.
    snap.status = "running".into();
    assert_eq!(
        map_key(key(KeyCode::Char('g')), &snap, &ui),
        Some(Command::Station(Action::ScriptKey { key: "g".into() }))
    );
    // b is not registered: still the dashboard's; space is always the e-stop.
    assert_eq!(
        map_key(key(KeyCode::Char('b')), &snap, &ui),
        Some(Command::Station(Action::DetectBlocks))
    );
    assert_eq!(
        map_key(key(KeyCode::Char(' ')), &snap, &ui),
        Some(Command::Station(Action::Estop))
    );
    let asking = armlab::tui::UiState {
        confirm_quit: true,
        ..Default::default()
    };
    assert_eq!(
        map_key(key(KeyCode::Char('q')), &snap, &asking),
        Some(Command::QuitNow)
    );
}

#[test]
fn the_end_effector_panel_shows_where_the_fitted_sag_model_says_the_tool_is() {
    let mut snap = base();
    let plain = screen(&snap, &UiState::default(), 160, 48);
    assert!(!plain.contains("aimed "), "{plain}");
    snap.compensated_pose = Some([201.0, 0.5, 112.4, std::f64::consts::PI, 0.0, 0.0]);
    let aimed = screen(&snap, &UiState::default(), 160, 48);
    assert!(
        aimed.contains("aimed   201.0      0.5    112.4 mm"),
        "{aimed}"
    );
}

/// `?` opens the list of every key of the mode (it only logged `no script key "?"`); `?` or
/// Esc closes it; the space bar still stops the arm while it shows.
#[test]
fn question_mark_opens_the_keys_and_space_still_stops() {
    let snap = base();
    let mut ui = UiState::default();
    let local = |k: KeyCode, ui: &mut UiState| {
        map_key(key(k), &snap, ui).and_then(|c| apply_local(c, &snap, ui))
    };
    assert!(local(KeyCode::Char('?'), &mut ui).is_none() && ui.keys_help);
    assert!(matches!(
        local(KeyCode::Char(' '), &mut ui),
        Some(Command::Station(armlab::runtime::Action::Estop))
    ));
    assert!(ui.keys_help, "the stop leaves the list up");
    assert!(local(KeyCode::Esc, &mut ui).is_none() && !ui.keys_help);
    assert!(local(KeyCode::Char('?'), &mut ui).is_none() && ui.keys_help);
    assert!(local(KeyCode::Char('?'), &mut ui).is_none() && !ui.keys_help);
}

/// While a task records in teach mode (the arm limp, a person at it), `o` and `c` drive the
/// gripper; while a task runs otherwise they are refused.
#[test]
fn the_gripper_keys_work_while_a_task_records_in_teach_mode() {
    let dir = tempfile::tempdir().unwrap();
    let script = write(
        dir.path(),
        "rec.lua",
        "assert(arm.teach(true))\nwhile true do time.sleep(0.05) end\n",
    );
    let mut rt = station(&script);
    rt.start();
    for _ in 0..20 {
        rt.step();
    }
    assert_eq!(rt.snapshot().mode, "teach");
    let mut ui = UiState::default();
    press(&mut rt, &mut ui, key(KeyCode::Char('c')));
    for _ in 0..200 {
        rt.step();
    }
    assert_eq!(rt.snapshot().gripper, "closed", "{:?}", rt.snapshot().log);
    // Out of teach mode, with a task running, the key is refused.
    let script = write(
        dir.path(),
        "run.lua",
        "while true do time.sleep(0.05) end\n",
    );
    let mut rt = station(&script);
    rt.start();
    rt.step();
    press(&mut rt, &mut ui, key(KeyCode::Char('c')));
    assert!(
        rt.snapshot()
            .log
            .iter()
            .any(|l| l.text.contains("the gripper key works when no task runs")),
        "{:?}",
        rt.snapshot().log
    );
}
