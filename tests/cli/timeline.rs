//! The timeline renders, parses as SVG, and shows what the trace says:
//! checked structurally (elements, classes, titles), not by pixels.

use rpl_harness::timeline::{render, Layout, Options};
use std::path::PathBuf;
use std::process::Command;

fn dir() -> PathBuf {
    let d = std::env::temp_dir().join(format!("rpl-timeline-{}", std::process::id()));
    std::fs::create_dir_all(&d).expect("dir");
    d
}

/// The case study's trace file, written by `rpl run --trace` (a file of
/// its own per call: the tests run in parallel, and one reading the file
/// while another rewrites it read a cut trace).
fn case_study_trace() -> String {
    static CALLS: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
    let n = CALLS.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let trace = dir().join(format!("ea-{n}.jsonl"));
    let o = Command::new(env!("CARGO_BIN_EXE_rpl"))
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args(["run", "examples/elder_assistant.rpl", "--quiet", "--trace"])
        .arg(&trace)
        .output()
        .expect("run");
    assert_eq!(o.status.code(), Some(0));
    std::fs::read_to_string(&trace).expect("trace")
}

fn texts(doc: &roxmltree::Document) -> Vec<String> {
    doc.descendants()
        .filter(|n| n.has_tag_name("text"))
        .filter_map(|n| n.text().map(str::to_owned))
        .collect()
}

fn class_count(doc: &roxmltree::Document, class: &str) -> usize {
    doc.descendants()
        .filter(|n| {
            n.attribute("class")
                .is_some_and(|c| c.split(' ').any(|x| x == class))
        })
        .count()
}

#[test]
fn the_trace_file_starts_with_a_header_and_has_sensor_lines() {
    let t = case_study_trace();
    let first: serde_json::Value = serde_json::from_str(t.lines().next().unwrap()).unwrap();
    assert_eq!(first["kind"], "header");
    assert_eq!(first["start"], "08:59:00.000");
    assert_eq!(first["period_us"], 10_000);
    assert_eq!(first["program"], "examples/elder_assistant.rpl");
    assert!(first["limits"]["budget"].is_u64());
    // The battery's values: 1.0 at the start, the drop at 12:00 (3 h in).
    assert!(t.contains(r#"{"tick":0,"t_ms":0,"kind":"sensor","sensor":"battery","value":1.0}"#));
    assert!(t.contains(r#""t_ms":10800000,"kind":"sensor","sensor":"battery","value":0.3}"#));
    let sensor_lines = t.matches(r#""kind":"sensor""#).count();
    assert!(
        sensor_lines < 2000,
        "a ramp costs a line per 10 s, not per tick: {sensor_lines}"
    );
}

#[test]
fn the_case_study_timeline_shows_states_marks_causes_and_the_battery() {
    let t = case_study_trace();
    let svg = render(
        &t,
        &Options {
            plot: vec!["battery".into()],
            ..Options::default()
        },
    )
    .expect("renders");
    let doc = roxmltree::Document::parse(&svg).expect("well-formed XML");
    let root = doc.root_element();
    assert_eq!(root.tag_name().name(), "svg");
    let width: f64 = root.attribute("width").unwrap().parse().unwrap();
    assert!(
        width <= rpl_harness::timeline::MAX_WIDTH,
        "{width}: it must not scroll"
    );
    let texts = texts(&doc);
    // Lanes, labelled on both sides.
    for lane in [
        "$CheckTrash",
        "$RemoveTrash",
        "$AvoidObstacle",
        "$BatteryCharging",
        "$CallForHelp",
        "$RemindTakeDrug",
    ] {
        assert_eq!(texts.iter().filter(|t| *t == lane).count(), 2, "{lane}");
    }
    // The legend names every state and every mark that lanes draw.
    for entry in [
        "running",
        "waiting",
        "suspended",
        "preempted",
        "not live",
        "call",
        "async call",
        "hook",
        "finished",
        "quit",
        "faulted",
        "event",
    ] {
        assert!(texts.iter().any(|t| t == entry), "legend lacks {entry}");
    }
    // Running is visible: its bars are at least 2 px wide.
    let running: Vec<f64> = doc
        .descendants()
        .filter(|n| n.attribute("class") == Some("state running"))
        .map(|n| n.attribute("width").unwrap().parse().unwrap())
        .collect();
    assert!(running.len() > 20, "{}", running.len());
    assert!(running.iter().all(|w| *w >= 2.0));
    // Calls, hooks and ends on the lanes; a preemption's cause on its bar.
    assert!(class_count(&doc, "async-call") > 20);
    assert!(class_count(&doc, "hook") >= 3);
    assert!(class_count(&doc, "finished") >= 7);
    assert!(
        texts.iter().any(|t| t == "legs held by $BatteryCharging"),
        "the cause is on the bar"
    );
    // Hover titles are in clock time, as the axis is (no --start: the
    // header gives it).
    let titles: Vec<&str> = doc
        .descendants()
        .filter(|n| n.has_tag_name("title"))
        .filter_map(|n| n.text())
        .collect();
    assert!(
        titles
            .iter()
            .any(|t| t.starts_with("$RemindTakeDrug running 09:00:00.000")),
        "{:?}",
        &titles[..5]
    );
    assert!(titles
        .iter()
        .any(|t| t.contains("preempted 11:59:10.010") && t.contains("held by $BatteryCharging")));
    // Each names its tick, for `rpl debug --at TICK`: the trace's.
    let low: serde_json::Value = case_study_trace()
        .lines()
        .filter_map(|l| serde_json::from_str::<serde_json::Value>(l).ok())
        .find(|r| r["kind"] == "event" && r["event"] == "BatteryLow")
        .expect("@BatteryLow in the trace");
    let tick = low["tick"].as_u64().expect("a tick");
    assert!(
        titles
            .iter()
            .any(|t| t.starts_with("@BatteryLow (detector)")
                && t.ends_with(&format!(" · tick {tick}"))),
        "{:?}",
        titles
            .iter()
            .filter(|t| t.contains("BatteryLow"))
            .collect::<Vec<_>>()
    );
    // A real axis: round ticks in clock time, every window's start, and
    // the quiet hours folded.
    assert!(texts.iter().any(|t| t == "12:00"), "a tick at 12:00");
    assert!(class_count(&doc, "tick") >= 2);
    assert!(class_count(&doc, "window-start") >= 10);
    assert!(class_count(&doc, "break") >= 10);
    // The battery plot: a line that falls at 12:00 and rises while
    // $BatteryCharging runs, with its range.
    let plot = doc
        .descendants()
        .find(|n| n.attribute("data-sensor") == Some("battery"))
        .expect("a battery plot");
    assert!(plot.descendants().any(|n| n.has_tag_name("polyline")));
    assert!(texts.iter().any(|t| t == "0.10 … 1"), "{texts:?}");
}

#[test]
fn proportional_mode_has_one_scale_and_no_breaks() {
    let t = case_study_trace();
    let svg = render(
        &t,
        &Options {
            layout: Layout::Proportional,
            ..Options::default()
        },
    )
    .expect("renders");
    let doc = roxmltree::Document::parse(&svg).expect("XML");
    assert_eq!(class_count(&doc, "break"), 0);
    let texts = texts(&doc);
    // A 24 h day at one scale: ticks every couple of hours.
    for hour in ["10:00", "14:00", "+1d 02:00"] {
        assert!(texts.iter().any(|t| t == hour), "{hour} in {texts:?}");
    }
}

#[test]
fn faulted_and_quit_behaviours_are_marked_not_empty() {
    let t = concat!(
        "{\"tick\":0,\"t_ms\":0,\"kind\":\"state\",\"behaviour\":\"A\",\"from\":\"inactive\",\"to\":\"running\",\"reason\":\"join by Go\"}\n",
        "{\"tick\":1,\"t_ms\":10,\"kind\":\"state\",\"behaviour\":\"A\",\"from\":\"running\",\"to\":\"faulted\",\"reason\":\"fault\"}\n",
        "{\"tick\":0,\"t_ms\":0,\"kind\":\"state\",\"behaviour\":\"B\",\"from\":\"inactive\",\"to\":\"waiting\",\"reason\":\"wait\"}\n",
        "{\"tick\":5,\"t_ms\":50,\"kind\":\"state\",\"behaviour\":\"B\",\"from\":\"waiting\",\"to\":\"quit\",\"reason\":\"quit by Stop\"}\n",
    );
    let svg = render(t, &Options::default()).expect("renders");
    let doc = roxmltree::Document::parse(&svg).expect("XML");
    assert_eq!(class_count(&doc, "faulted"), 1);
    assert_eq!(class_count(&doc, "quit"), 1);
    assert_eq!(class_count(&doc, "finished"), 0);
    // No header: the axis is run time.
    assert!(texts(&doc).iter().any(|t| t.ends_with('s')));
}

#[test]
fn a_broken_trace_or_a_missing_sensor_is_an_error() {
    let e = render(
        "{\"tick\":0,\"t_ms\":0,\"kind\":\"event\"}\nnot json\n",
        &Options::default(),
    )
    .unwrap_err();
    assert_eq!(e.line, 2);
    assert!(render("", &Options::default()).is_ok());
    let e = render(
        "{\"tick\":0,\"t_ms\":0,\"kind\":\"sensor\",\"sensor\":\"battery\",\"value\":1.0}\n",
        &Options {
            plot: vec!["sonar".into()],
            ..Options::default()
        },
    )
    .unwrap_err();
    assert!(
        e.message.contains("no values of sensor `sonar`") && e.message.contains("it has: battery"),
        "{e}"
    );
}

/// Hostile-input finding 8 (timeline): every lane drew its intervals in
/// every window they crossed, so a small trace with many quiet gaps and
/// long-lived behaviours made a picture far bigger than itself. At most
/// 24 windows are drawn, the shortest gaps closed, so a state record costs
/// at most 24 rectangles.
#[test]
fn the_timeline_stays_proportional_to_its_trace() {
    let mut t = String::new();
    for b in 0..200 {
        t += &format!(
            "{{\"tick\":0,\"t_ms\":0,\"kind\":\"state\",\"behaviour\":\"B{b}\",\"from\":\"inactive\",\"to\":\"waiting\",\"reason\":\"wait\"}}\n"
        );
    }
    for i in 1..=2000u64 {
        let ms = i * 120_000 + i * i;
        t += &format!(
            "{{\"tick\":{i},\"t_ms\":{ms},\"kind\":\"event\",\"event\":\"E\",\"args\":[],\"source\":\"host\"}}\n"
        );
    }
    let svg = render(&t, &Options::default()).expect("renders");
    let rects = svg.matches("<rect").count();
    assert!(
        rects <= 200 * 24 + 200,
        "{rects} rectangles for a {} byte trace",
        t.len()
    );
    assert!(
        svg.len() < 64 * t.len(),
        "{} bytes of SVG for {} of trace",
        svg.len(),
        t.len()
    );
}

/// Issue 32, item 8: lanes are found in log time (a linear search made
/// 80,000 behaviours take 11.4 s).
#[test]
fn many_lanes_render_in_reasonable_time() {
    let mut jsonl = String::new();
    for i in 0..80_000 {
        jsonl.push_str(&format!(
            "{{\"tick\":0,\"t_ms\":0,\"kind\":\"state\",\"behaviour\":\"B{i}\",\"from\":\"inactive\",\"to\":\"running\",\"reason\":\"join\"}}\n"
        ));
    }
    let t = std::time::Instant::now();
    let svg = render(&jsonl, &Options::default()).expect("renders");
    assert!(svg.contains("B79999"));
    assert!(
        t.elapsed() < std::time::Duration::from_secs(10),
        "{:?}",
        t.elapsed()
    );
}
