//! The timeline renders, parses as SVG, and shows what the trace says.

use std::process::Command;

#[test]
fn the_case_study_timeline_renders_and_parses() {
    let dir = std::env::temp_dir().join(format!("rpl-timeline-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("dir");
    let trace = dir.join("ea.jsonl");
    let svg = dir.join("ea.svg");
    let rpl = env!("CARGO_BIN_EXE_rpl");
    let root = env!("CARGO_MANIFEST_DIR");
    let o = Command::new(rpl)
        .current_dir(root)
        .args(["run", "examples/elder_assistant.rpl", "--quiet", "--trace"])
        .arg(&trace)
        .output()
        .expect("run");
    assert_eq!(o.status.code(), Some(0));
    let o = Command::new(rpl)
        .current_dir(root)
        .args(["timeline"])
        .arg(&trace)
        .arg("-o")
        .arg(&svg)
        .args(["--start", "08:59"])
        .output()
        .expect("timeline");
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let text = std::fs::read_to_string(&svg).expect("svg written");
    let doc = roxmltree::Document::parse(&text).expect("the SVG is well-formed XML");
    assert_eq!(doc.root_element().tag_name().name(), "svg");
    let texts: Vec<String> = doc
        .descendants()
        .filter(|n| n.has_tag_name("text"))
        .filter_map(|n| n.text().map(str::to_owned))
        .collect();
    for lane in [
        "$CheckTrash",
        "$RemoveTrash",
        "$AvoidObstacle",
        "$BatteryCharging",
        "$CallForHelp",
        "$RemindTakeDrug",
    ] {
        assert!(texts.iter().any(|t| t == lane), "no lane for {lane}");
    }
    for event in ["@Every9AM", "@TrashChecked", "@HelpVoice", "@BatteryLow"] {
        assert!(texts.iter().any(|t| t == event), "no marker for {event}");
    }
    assert!(
        texts
            .iter()
            .any(|t| t == "09:00:00" || t.starts_with("08:59")),
        "the axis shows the clock: {texts:?}"
    );
    assert!(
        texts.iter().any(|t| t.starts_with('…')),
        "quiet hours are folded"
    );
    let preempted = doc
        .descendants()
        .filter(|n| n.attribute("fill") == Some("#d9534f"))
        .count();
    assert!(
        preempted >= 3,
        "preempted stretches are drawn (legend + CheckTrash twice)"
    );
}

#[test]
fn a_broken_trace_is_an_error_with_its_line() {
    assert_eq!(
        rpl::timeline::render(
            "{\"tick\":0,\"t_ms\":0,\"kind\":\"event\"}\nnot json\n",
            None
        )
        .map(|_| ())
        .unwrap_err()
        .line,
        2
    );
    assert!(rpl::timeline::render("", None).is_ok());
}

/// Hostile-input finding 8 (timeline): every lane drew its intervals in
/// every window they crossed, so a small trace with many quiet gaps and
/// long-lived behaviours made a picture far bigger than itself. At most
/// 48 windows are drawn (the case study's day has 26), the shortest gaps
/// folded in, so a state record costs at most 48 rectangles.
#[test]
fn the_timeline_stays_proportional_to_its_trace() {
    let mut t = String::new();
    for b in 0..200 {
        t += &format!(
            "{{\"tick\":0,\"t_ms\":0,\"kind\":\"state\",\"behaviour\":\"B{b}\",\"from\":\"inactive\",\"to\":\"waiting\",\"reason\":\"wait\"}}\n"
        );
    }
    // 2,000 events, each after a gap long enough to be folded.
    for i in 1..=2000u64 {
        let ms = i * 120_000 + i * i;
        t += &format!(
            "{{\"tick\":{i},\"t_ms\":{ms},\"kind\":\"event\",\"event\":\"E\",\"args\":[],\"source\":\"host\"}}\n"
        );
    }
    let svg = rpl::timeline::render(&t, None).expect("renders");
    let rects = svg.matches("<rect").count();
    assert!(
        rects <= 200 * 48 + 200,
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
