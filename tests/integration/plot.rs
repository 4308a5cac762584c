//! `tandem plot`: figures of recorded runs of every shipped mission (files, pixel size, not
//! blank), the series they draw against what was recorded, segments and damaged files,
//! clear errors, the gain study, and the Foxglove layout.

use crate::common;

use std::path::{Path, PathBuf};

use tandem::sim::{Simulation, Summary};
use tandem_messages::topics::Msg;
use tandem_messages::{ControllerStatus, CoopRequest, CoopVelocity, PlantState, PlantTiming};
use tandem_missions::Mission;
use tandem_plot::extract::{figures, task_status};
use tandem_plot::{Content, Figure};
use tandem_recording::Recording;

/// What the run produced, captured in-process next to the recording.
#[derive(Default)]
struct Captured {
    states: Vec<PlantState>,
    statuses: Vec<ControllerStatus>,
    requests: Vec<CoopRequest>,
    coop: Vec<CoopVelocity>,
}

/// Records `config` (with `overrides`) to `path` as `tandem sim --record` does.
fn record(config: &str, overrides: &[String], path: &Path) -> (Summary, Captured) {
    let config = common::config(config);
    let mission = Mission::load(&config, overrides).unwrap();
    let mut rec = tandem_recording::Recorder::create(path, &mission).unwrap();
    rec.config(Path::new(&config), overrides).unwrap();
    let mut sim = Simulation::new(mission).unwrap();
    let mut cap = Captured::default();
    let summary = sim
        .run_messages(|m| {
            record_one(&mut rec, m);
            match m {
                Msg::State(s) => cap.states.push(*s),
                Msg::Status(s) => cap.statuses.push(*s),
                Msg::Request(r) => cap.requests.push(*r),
                Msg::Velocity(v) => cap.coop.push(*v),
                _ => {}
            }
        })
        .unwrap();
    rec.finish().unwrap();
    (summary, cap)
}

fn record_one(rec: &mut tandem_recording::Recorder, m: Msg<'_>) {
    rec.record(m).unwrap();
}

fn dir(name: &str) -> PathBuf {
    let d = common::run_dir("plot", name);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Decodes a PNG: `(width, height, variance of the grey levels)`.
fn png_stats(path: &Path) -> (u32, u32, f64) {
    let decoder = png::Decoder::new(std::fs::File::open(path).unwrap());
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap();
    let channels = info.color_type.samples();
    let grey: Vec<f64> = buf[..info.buffer_size()]
        .chunks(channels)
        .map(|p| p.iter().take(3).map(|&c| f64::from(c)).sum::<f64>() / 3.0)
        .collect();
    let mean = grey.iter().sum::<f64>() / grey.len() as f64;
    let var = grey.iter().map(|g| (g - mean).powi(2)).sum::<f64>() / grey.len() as f64;
    (info.width, info.height, var)
}

fn figure<'a>(figs: &'a [Figure], name: &str) -> &'a Figure {
    figs.iter().find(|f| f.name == name).unwrap_or_else(|| {
        panic!(
            "no figure {name}: {:?}",
            figs.iter().map(|f| &f.name).collect::<Vec<_>>()
        )
    })
}

fn ys(fig: &Figure, panel: &str, series: &str) -> Vec<(f64, f64)> {
    fig.panel(panel)
        .unwrap_or_else(|| panic!("{}: no panel {panel}", fig.name))
        .series(series)
        .unwrap_or_else(|| panic!("{}/{panel}: no series {series}", fig.name))
        .points
        .clone()
}

/// Every figure of a mission is written as PNG and SVG, at its size, and is not blank.
fn check_written(figs: &[Figure], out: &Path, expected: &[&str]) {
    let files = tandem_plot::write_all(figs, out).unwrap();
    assert_eq!(files.len(), 2 * figs.len());
    for name in expected {
        let f = figure(figs, name);
        let png = out.join(format!("{name}.png"));
        let svg = out.join(format!("{name}.svg"));
        let (w, h, var) = png_stats(&png);
        assert_eq!((w, h), f.size(), "{name}");
        // A white page has variance 0; lines, text and shades give hundreds.
        assert!(var > 50.0, "{name}: pixel variance {var}");
        let text = std::fs::read_to_string(&svg).unwrap();
        assert!(
            text.starts_with("<svg") && text.contains("<polyline"),
            "{name}.svg"
        );
    }
}

#[test]
fn uvms_figures_are_written_and_draw_the_recorded_altitude_and_actions() {
    let d = dir("uvms");
    let file = d.join("uvms.mcap");
    let (summary, cap) = record("uvms_nodule", &[], &file);
    let rec = Recording::read(&file).unwrap();
    let mission = rec.mission(&file, None, &[]).unwrap();
    let figs = figures(&mission, &rec);
    check_written(
        &figs,
        &tandem_plot::default_out_dir(&file),
        &[
            "altitude_attitude",
            "vehicle_goal",
            "vehicle_nodule",
            "tool_nodule",
        ],
    );
    assert!(d.join("uvms-plots/altitude_attitude.png").is_file());

    // One point per recorded state, at its time, with its altitude.
    let alt = ys(
        figure(&figs, "altitude_attitude"),
        "vehicle altitude above the seabed",
        "altitude",
    );
    assert_eq!(alt.len(), cap.states.len());
    for (k, (t, a)) in alt.iter().enumerate() {
        assert_eq!(*a, cap.states[k].robots[0].altitude);
        assert!((t - cap.states[k].time_s).abs() < 1e-9);
    }
    // The actions shaded are the run's, from its starts to the end.
    let spans = &figure(&figs, "vehicle_goal").spans;
    assert_eq!(spans.len(), summary.actions.len());
    for (s, a) in spans.iter().zip(&summary.actions) {
        assert_eq!(s.name, a.name);
        assert!(
            (s.start - a.start_s).abs() < 1e-9,
            "{}: {} vs {}",
            s.name,
            s.start,
            a.start_s
        );
    }
    for w in spans.windows(2) {
        assert_eq!(w[0].end, w[1].start);
    }
    assert!((spans.last().unwrap().end - cap.states.last().unwrap().time_s).abs() < 1e-9);

    // The derived distances agree with what the controller computed for its tasks.
    let task = |name: &str| mission.task_index(name).unwrap();
    let goal = ys(
        figure(&figs, "vehicle_goal"),
        "distance to the vehicle goal",
        "|distance|",
    );
    let tool = ys(
        figure(&figs, "tool_nodule"),
        "tool distance to the nodule",
        "|distance|",
    );
    for (k, s) in cap.statuses.iter().enumerate() {
        let vp = task_status(s, task("vehicle_position")).unwrap();
        assert!((goal[k].1 - vp.error).abs() < 1e-12, "tick {k}");
        let tp = task_status(s, task("tool_position")).unwrap();
        assert!((tool[k].1 - tp.error).abs() < 1e-12, "tick {k}");
    }
}

#[test]
fn panda_figures_draw_the_recorded_joints_goal_errors_and_cooperation() {
    for config in ["bimanual", "cooperative", "cooperative_course"] {
        let d = dir(config);
        let file = d.join("run.mcap");
        let (_, cap) = record(config, &[], &file);
        let rec = Recording::read(&file).unwrap();
        let mission = rec.mission(&file, None, &[]).unwrap();
        let figs = figures(&mission, &rec);
        let mut expected = vec!["grasp_stress"];
        if mission.is_cooperative() {
            expected.push("cooperation");
        }
        let names: Vec<String> = ["velocity", "goals", "joints"]
            .iter()
            .flat_map(|f| {
                mission
                    .robots
                    .iter()
                    .map(move |r| format!("{f}_{}", r.name))
            })
            .collect();
        expected.extend(names.iter().map(String::as_str));
        check_written(&figs, &d.join("plots"), &expected);

        for (r, robot) in mission.robots.iter().enumerate() {
            // Joint positions: every recorded state.
            let q4 = ys(
                figure(&figs, &format!("joints_{}", robot.name)),
                "joint 4",
                "q4",
            );
            assert_eq!(q4.len(), cap.states.len(), "{config}");
            for (k, (_, q)) in q4.iter().enumerate() {
                assert_eq!(*q, cap.states[k].robots[r].q[3]);
            }
            // Distance to each goal: the controller's status while its action runs.
            let spec = mission
                .controllers()
                .into_iter()
                .find(|c| c.robots.contains(&r))
                .unwrap();
            let statuses: Vec<_> = cap
                .statuses
                .iter()
                .filter(|s| s.controller as usize == spec.index)
                .collect();
            let goals = figure(&figs, &format!("goals_{}", robot.name));
            let Content::Lines(series) = &goals.panel("distance to the goal").unwrap().content
            else {
                panic!("lines")
            };
            assert!(!series.is_empty());
            for s in series {
                let i = mission.task_index(&s.label).unwrap();
                assert_eq!(s.points.len(), statuses.len());
                let mut drawn = 0;
                for (p, st) in s.points.iter().zip(&statuses) {
                    if mission.actions[st.action as usize].tasks.contains(i) {
                        assert_eq!(p.1, task_status(st, i).unwrap().error);
                        drawn += 1;
                    } else {
                        assert!(p.1.is_nan());
                    }
                }
                assert!(drawn > 0, "{config}: {} never drawn", s.label);
            }
        }
        if mission.is_cooperative() {
            let coop = figure(&figs, "cooperation");
            let left: Vec<_> = cap.requests.iter().filter(|q| q.robot == 0).collect();
            let nc = ys(coop, "left: object linear velocity", "x non-cooperative");
            assert_eq!(nc.len(), left.len());
            for (p, q) in nc.iter().zip(&left) {
                assert_eq!(p.1, q.xdot_nc[3]);
            }
            let mu = ys(coop, "cooperation weights mu", "right");
            assert_eq!(mu.len(), cap.coop.len());
            for (p, c) in mu.iter().zip(&cap.coop) {
                assert_eq!(p.1, c.weights[1]);
            }
        }
        let stress = ys(figure(&figs, "grasp_stress"), "position", "position");
        for (p, s) in stress.iter().zip(&cap.states) {
            assert_eq!(p.1, s.object.stress_position_m * 1e3);
        }
    }
}

#[test]
fn a_restarted_loggers_segments_are_read_in_order_and_a_damaged_one_up_to_the_cut() {
    let d = dir("segments");
    let whole = d.join("whole.mcap");
    let (_, cap) = record("cooperative_course", &[], &whole);
    // Two segments that overlap by one tick (the history a restarted logger receives),
    // the first cut short as a killed logger leaves it.
    let mission = Mission::load(common::config("cooperative_course"), &[]).unwrap();
    let split = cap.states.len() / 2;
    for (name, range) in [
        ("run.mcap", 0..split + 1),
        ("run.1.mcap", split..cap.states.len()),
    ] {
        let mut rec = tandem_recording::Recorder::create(&d.join(name), &mission).unwrap();
        rec.config(Path::new(&common::config("cooperative_course")), &[])
            .unwrap();
        for s in &cap.states[range] {
            rec.record(Msg::Phase(&s.phase)).unwrap();
            rec.record(Msg::State(s)).unwrap();
        }
        rec.finish().unwrap();
    }
    let first = d.join("run.mcap");
    let bytes = std::fs::read(&first).unwrap();
    std::fs::write(&first, &bytes[..bytes.len() / 2]).unwrap();
    std::fs::write(d.join("run.json"), "{}").unwrap();

    let rec = Recording::read(&d).unwrap();
    assert_eq!(rec.files, vec![first.clone(), d.join("run.1.mcap")]);
    assert_eq!(rec.truncated, vec![first]);
    // Tick order, each tick once, the second segment whole, the first up to the cut.
    let ticks: Vec<u64> = rec.states.iter().map(|s| s.msg.header.tick).collect();
    assert!(ticks.windows(2).all(|w| w[0] < w[1]));
    let n = cap.states.len() as u64;
    assert!(ticks.ends_with(&(split as u64..n).collect::<Vec<_>>()));
    assert!(ticks.len() < cap.states.len() + 1);
    assert_eq!(tandem_plot::default_out_dir(&d), d.join("plots"));
    assert_eq!(
        tandem_plot::default_out_dir(&d.join("run.mcap")),
        d.join("plots")
    );
}

#[test]
fn a_real_time_runs_timing_is_drawn_from_its_summary_statistics() {
    let d = dir("timing");
    let file = d.join("rt.mcap");
    let mission = Mission::load(common::config("cooperative_course"), &[]).unwrap();
    let mut rec = tandem_recording::Recorder::create(&file, &mission).unwrap();
    rec.record(Msg::State(&PlantState::default())).unwrap();
    let mut timing = PlantTiming {
        ticks: 1000,
        lateness_us: [12.0, 48.0, 310.0],
        deadline_misses: 2,
        longest_miss_run: 1,
        ..PlantTiming::default()
    };
    timing.latency_us[..2].copy_from_slice(&[[80.0, 150.0, 900.0], [85.0, 160.0, 950.0]]);
    timing.stages_us[0] = [
        [8.0, 12.0, 16.0],
        [12.0, 18.0, 24.0],
        [60.0, 90.0, 120.0],
        [10.0, 40.0, 50.0],
        [5.0, 9.0, 12.0],
        [40.0, 70.0, 90.0],
        [870.0, 980.0, 1500.0],
    ];
    rec.record(Msg::Timing(&timing)).unwrap();
    rec.finish().unwrap();
    let rec = Recording::read(&file).unwrap();
    // No config stored in this file: it must be given.
    let err = rec.mission(&file, None, &[]).unwrap_err().to_string();
    assert!(err.contains("--config"), "{err}");
    let mission = rec
        .mission(
            &file,
            Some(Path::new(&common::config("cooperative_course"))),
            &[],
        )
        .unwrap();
    let figs = figures(&mission, &rec);
    let t = figure(&figs, "timing");
    let Content::Bars(bars) = &t.panels[0].content else {
        panic!("bars")
    };
    assert_eq!(
        bars.iter().map(|b| b.1).collect::<Vec<_>>(),
        timing.lateness_us.to_vec()
    );
    let Content::Bars(right) = &t.panels[2].content else {
        panic!("bars")
    };
    assert_eq!(right[2].1, 950.0);
    // The left arm's period as a timeline: each stage starts where the medians before it
    // end; the command's wait (the slack) is in the title, not drawn.
    let Content::Timeline(stages) = &t.panels[3].content else {
        panic!("a timeline")
    };
    assert!(t.panels[3].title.starts_with("left: period stages"));
    assert!(
        t.panels[3].title.contains("waits 870 us (p99 980)"),
        "{}",
        t.panels[3].title
    );
    let starts: Vec<f64> = stages.iter().map(|s| s.start).collect();
    assert_eq!(starts, [0.0, 8.0, 20.0, 80.0, 90.0, 95.0]);
    assert_eq!((stages[1].label.as_str(), stages[1].p50), ("step", 12.0));
    assert_eq!((stages[2].p50, stages[2].p99), (60.0, 90.0), "first pass");
    assert_eq!(stages[5].label, "second pass");
    assert_eq!(
        t.panels.len(),
        4,
        "no stages measured for the right arm: no panel"
    );
    check_written(&figs, &d.join("plots"), &["timing"]);
}

#[test]
fn errors_name_the_path_and_what_was_expected() {
    let d = dir("errors");
    let missing = d.join("nope");
    let e = format!("{:#}", Recording::read(&missing).unwrap_err());
    assert!(e.contains("nope") && e.contains("no such file"), "{e}");
    let e = format!("{:#}", Recording::read(&d).unwrap_err());
    assert!(
        e.contains("not a run directory") && e.contains("run.mcap"),
        "{e}"
    );
    let text = d.join("notes.mcap");
    std::fs::write(&text, "hello").unwrap();
    let e = format!("{:#}", Recording::read(&text).unwrap_err());
    assert!(
        e.contains("notes.mcap") && e.contains("not an MCAP file"),
        "{e}"
    );
    // A valid MCAP without the tandem channels.
    let other = d.join("other.mcap");
    let mut w = mcap::Writer::new(std::io::BufWriter::new(
        std::fs::File::create(&other).unwrap(),
    ))
    .unwrap();
    let ch = w
        .add_channel(0, "/camera", "json", &Default::default())
        .unwrap();
    w.write_to_known_channel(
        &mcap::records::MessageHeader {
            channel_id: ch,
            sequence: 0,
            log_time: 0,
            publish_time: 0,
        },
        b"{}",
    )
    .unwrap();
    w.finish().unwrap();
    drop(w);
    let e = format!("{:#}", Recording::read(&other).unwrap_err());
    assert!(
        e.contains("other.mcap") && e.contains("not a tandem recording"),
        "{e}"
    );

    // The command: exit 2 with the message.
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_tandem"))
        .arg("plot")
        .arg(&missing)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("nope"));
}

#[test]
fn the_command_writes_the_figures_next_to_a_recording() {
    let d = dir("cli");
    let file = d.join("course.mcap");
    record("cooperative_course", &[], &file);
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_tandem"))
        .arg("plot")
        .arg(&file)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let listed = String::from_utf8_lossy(&out.stdout);
    assert!(listed.lines().count() >= 2 * 8, "{listed}");
    for line in listed.lines() {
        assert!(Path::new(line).is_file(), "{line}");
        assert!(line.contains("course-plots"), "{line}");
    }
}

#[test]
fn the_gain_study_draws_one_line_per_value() {
    let config = common::config("uvms_nodule");
    let values = ["0.2".to_string(), "0.8".to_string()];
    // A short mission: the alignment action starts at about 6 s.
    let overrides = ["mission.max_time_s=12.0".to_string()];
    let fig = tandem::study::run(&tandem::study::Study {
        config: Path::new(&config),
        overrides: &overrides,
        param: "tasks.alignment.gain",
        values: &values,
        metric: None,
    })
    .unwrap();
    let Content::Lines(lines) = &fig.panels[0].content else {
        panic!("lines")
    };
    assert_eq!(lines.len(), 2);
    assert!(lines[0].label.contains("= 0.2") && lines[1].label.contains("= 0.8"));
    // Both start from the same misalignment; the higher gain aligns faster.
    assert_eq!(lines[0].points[0], lines[1].points[0]);
    assert_eq!(lines[0].points.len(), lines[1].points.len());
    assert!(lines[0].points.len() > 2000);
    let last = |i: usize| lines[i].points.last().unwrap().1;
    assert!(last(1) < last(0), "{} vs {}", last(1), last(0));
    let d = dir("study");
    check_written(std::slice::from_ref(&fig), &d, &["gain_study"]);
    assert!(tandem::study::run(&tandem::study::Study {
        config: Path::new(&config),
        overrides: &overrides,
        param: "mission.dt",
        values: &values,
        metric: None,
    })
    .is_err());
}

#[test]
fn the_foxglove_layout_parses_and_uses_recorded_topics() {
    let path = format!("{}/docs/foxglove-layout.json", env!("CARGO_MANIFEST_DIR"));
    let layout: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    let configs = layout["configById"].as_object().expect("configById");
    assert!(layout["layout"].is_object() || layout["layout"].is_string());
    let text = serde_json::to_string(configs).unwrap();
    assert!(
        text.contains("\"followTf\":\"world\""),
        "3D panel follows world"
    );
    // Every message path names a topic the recorder writes.
    let known = [
        "/plant/state",
        "/mission/phase",
        "/coop/velocity",
        "/coop/request/",
        "/controller/",
        "/command/",
        "/events",
        "/tf",
        "/scene",
        "/plant/timing",
    ];
    let mut paths = 0;
    for (_, panel) in configs {
        for v in panel.to_string().split('"').filter(|s| s.starts_with('/')) {
            assert!(known.iter().any(|k| v.starts_with(k)), "{v}");
            paths += 1;
        }
    }
    assert!(paths >= 5);
    // The apps read the 3D panel's frame settings under `scene` only.
    let panel = &configs["3D!tandem"];
    assert!(
        panel.get("transforms").is_none(),
        "frame settings at the top are ignored"
    );
    assert!(panel["scene"]["transforms"].is_object());
}

/// Whether a message path's fields (`robots[0].q[3]`) are in `schema` (ros2msg: the root's
/// fields, then `MSG: name` and the fields of each struct it uses). A field indexed is an
/// array (`float64[7]`, `tandem/RobotState[]`).
fn ros_schema_has(schema: &str, fields: &str) -> bool {
    let mut blocks = schema.split(
        "\n================================================================================\n",
    );
    let mut defs = std::collections::BTreeMap::new();
    defs.insert("", blocks.next().unwrap());
    for b in blocks {
        let (head, body) = b.split_once('\n').unwrap();
        defs.insert(head.strip_prefix("MSG: ").unwrap(), body);
    }
    let mut def = defs[""];
    for part in fields.split('.') {
        let (name, indices) = part.split_once('[').unwrap_or((part, ""));
        let Some(ty) = def.lines().find_map(|l| {
            let (ty, n) = l.split_once(' ')?;
            (n == name).then_some(ty)
        }) else {
            return false;
        };
        if ty.contains('[') == indices.is_empty() {
            return false;
        }
        let base = ty.split('[').next().unwrap();
        if let Some(d) = defs.get(base) {
            def = d;
        }
    }
    true
}

/// Whether a message path's fields (`robots[0].q[3]`) are in `schema` (a JSON Schema
/// with inline subschemas).
fn schema_has(schema: &serde_json::Value, fields: &str) -> bool {
    let mut s = schema;
    for part in fields.split('.') {
        let (name, indices) = part.split_once('[').unwrap_or((part, ""));
        let Some(next) = s.pointer(&format!("/properties/{name}")) else {
            return false;
        };
        s = next;
        for _ in indices.split('[').filter(|i| !i.is_empty()) {
            let Some(items) = s.get("items") else {
                return false;
            };
            s = items;
        }
    }
    true
}

#[test]
fn every_plotted_path_of_the_layout_is_in_a_schema_the_apps_read() {
    let path = format!("{}/docs/foxglove-layout.json", env!("CARGO_MANIFEST_DIR"));
    let layout = std::fs::read_to_string(&path).unwrap();
    let mut schemas = std::collections::BTreeMap::new();
    let mut ros_schemas = std::collections::BTreeMap::new();
    for mission in ["cooperative", "uvms_nodule"] {
        let m = Mission::load(common::config(mission), &[]).unwrap();
        let names = tandem_recording::topics::Names::of(&m);
        use tandem_recording::channels::{channels, Payloads};
        for c in channels(&names, Payloads::Json).unwrap() {
            let schema: serde_json::Value = serde_json::from_str(&c.schema).unwrap();
            let bad = tandem_recording::schema::unreadable(&schema);
            assert!(bad.is_empty(), "{}: {bad:?}", c.topic);
            schemas.insert(c.topic, schema);
        }
        // A recording's payloads are CDR: the same paths in their ros2msg schemas.
        for c in channels(&names, Payloads::Cdr).unwrap() {
            if c.schema_encoding == "ros2msg" {
                ros_schemas.insert(c.topic, c.schema);
            }
        }
    }
    let mut checked = 0;
    for v in layout
        .split('"')
        .filter(|s| s.starts_with('/') && s.contains('.'))
    {
        let (topic, fields) = v.split_once('.').unwrap();
        let schema = schemas
            .get(topic)
            .unwrap_or_else(|| panic!("{v}: no channel"));
        assert!(schema_has(schema, fields), "{v} is not in {topic}'s schema");
        let ros = &ros_schemas[topic];
        assert!(
            ros_schema_has(ros, fields),
            "{v} is not in {topic}'s ros2msg schema"
        );
        checked += 1;
    }
    assert!(checked >= 20, "{checked} paths");
}

#[test]
fn a_real_time_runs_per_tick_timing_is_drawn_as_histograms() {
    let d = dir("timing-per-tick");
    let file = d.join("rt.mcap");
    let mission = Mission::load(common::config("cooperative_course"), &[]).unwrap();
    let mut rec = tandem_recording::Recorder::create(&file, &mission).unwrap();
    rec.config(Path::new(&common::config("cooperative_course")), &[])
        .unwrap();
    // Lateness per tick; the left arm held (no command) at the last tick.
    let lateness = [10.0, 30.0, 30.0, 260.0, 2500.0];
    for (k, late) in lateness.iter().enumerate() {
        let mut s = PlantState::default();
        s.header.tick = k as u64;
        s.lateness_us = *late;
        s.command_latency_us[..2].copy_from_slice(&[if k == 4 { 0.0 } else { 120.0 }, 450.0]);
        rec.record(Msg::State(&s)).unwrap();
    }
    rec.finish().unwrap();
    let rec = Recording::read(&file).unwrap();
    let mission = rec.mission(&file, None, &[]).unwrap();
    let figs = figures(&mission, &rec);
    let t = figure(&figs, "timing");
    let counts = |panel: usize| -> Vec<(String, f64)> {
        let Content::Bars(bars) = &t.panels[panel].content else {
            panic!("bars")
        };
        bars.iter().filter(|b| b.1 > 0.0).cloned().collect()
    };
    let bin = |label: &str, n: f64| (label.to_string(), n);
    assert_eq!(
        counts(0),
        [
            bin("0", 1.0),
            bin("25", 2.0),
            bin("200", 1.0),
            bin("2000+", 1.0)
        ]
    );
    // Held ticks have no latency: four of the left arm's five.
    assert_eq!(counts(1), [bin("100", 4.0)]);
    assert_eq!(counts(2), [bin("400", 5.0)]);
    assert_eq!(t.panels[0].y_label, "ticks");
    check_written(&figs, &d.join("plots"), &["timing"]);
}
