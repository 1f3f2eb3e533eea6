//! `rpl timeline`: a picture of what the behaviours did, and why, from a
//! JSONL trace (`docs/timeline.md`).
//!
//! One lane per behaviour, coloured by state over virtual time, with the
//! calls, hooks and ends (finished, quit, faulted) marked on it; the events
//! above the lanes; line charts of chosen sensors above them; a time axis
//! in clock time with ticks at round steps. Quiet stretches longer than a
//! minute are folded into narrow breaks labelled with the time they skip
//! (`Layout::Folded`), or the axis is proportional (`Layout::Proportional`).
//! The picture is at most [`MAX_WIDTH`] px wide, so that it never scrolls
//! and its lane labels (on both sides) stay in view.

use serde_json::Value as Json;
use std::collections::BTreeMap;
use std::fmt::Write;

/// A trace that cannot be drawn.
#[derive(Debug, PartialEq, Eq)]
pub struct TimelineError {
    /// The 1-based line of the trace.
    pub line: usize,
    /// What is wrong.
    pub message: String,
}

impl std::fmt::Display for TimelineError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "line {}: {}", self.line, self.message)
    }
}

impl std::error::Error for TimelineError {}

/// How time maps to x.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Layout {
    /// Quiet stretches over a minute are folded into breaks.
    Folded,
    /// One scale for the whole run.
    Proportional,
}

/// What to draw.
#[derive(Clone, Debug)]
pub struct Options {
    /// The clock at tick 0 in ms, for the axis; `None`: the trace's header
    /// says, else run time.
    pub start_ms: Option<f64>,
    /// Sensors to plot above the lanes, by name.
    pub plot: Vec<String>,
    /// Folded or proportional.
    pub layout: Layout,
}

impl Default for Options {
    fn default() -> Options {
        Options {
            start_ms: None,
            plot: Vec::new(),
            layout: Layout::Folded,
        }
    }
}

/// The widest picture drawn, in px.
pub const MAX_WIDTH: f64 = 1600.0;
/// Quiet stretches longer than this are folded.
const FOLD_MS: f64 = 60_000.0;
/// Time shown around each episode.
const PAD_MS: f64 = 2_000.0;
/// Most windows drawn (the narrowest gaps are closed past it); at most
/// as many as fit the width at their narrowest.
const MAX_WINDOWS: usize = 24;
/// The narrowest window, in px.
const MIN_WINDOW_PX: f64 = 34.0;
/// A break between windows, in px.
const BREAK_PX: f64 = 14.0;

/// Every state a lane can show, with its colour, in legend order.
const STATES: [(&str, &str); 5] = [
    ("running", "#1f8a3b"),
    ("waiting", "#a8d5b5"),
    ("suspended", "#f0a030"),
    ("preempted", "#d9534f"),
    ("not live", "#ffffff"),
];

/// Marks on a lane, with their glyph and colour, in legend order.
const MARKS: [(&str, &str, &str); 6] = [
    ("call", "|", "#333333"),
    ("async call", "▸", "#333333"),
    ("hook", "◆", "#7a4fb5"),
    ("finished", "●", "#2a6fdb"),
    ("quit", "■", "#777777"),
    ("faulted", "✖", "#b00020"),
];

fn state_colour(state: &str) -> &'static str {
    STATES
        .iter()
        .find(|s| s.0 == state)
        .map_or("#dddddd", |s| s.1)
}

fn mark(kind: &str) -> (&'static str, &'static str) {
    MARKS
        .iter()
        .find(|m| m.0 == kind)
        .map_or(("?", "#000000"), |m| (m.1, m.2))
}

fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// `1h02m`, `5m30s`, `3.5s`: a length of time.
fn span_text(ms: f64) -> String {
    let s = (ms / 1000.0).round() as i64;
    if s >= 3600 {
        format!("{}h{:02}m", s / 3600, s / 60 % 60)
    } else if s >= 60 {
        format!("{}m{:02}s", s / 60, s % 60)
    } else {
        format!("{:.1}s", ms / 1000.0)
    }
}

struct Interval {
    from_ms: f64,
    to_ms: f64,
    state: String,
    why: String,
}

struct Mark {
    t: f64,
    kind: &'static str,
    title: String,
}

/// What the trace says, by lane.
#[derive(Default)]
struct Trace {
    lanes: Vec<String>,
    /// The lanes' names, to find one in log time (a linear search made
    /// 80,000 behaviours take seconds).
    lane_set: std::collections::BTreeSet<String>,
    intervals: BTreeMap<String, Vec<Interval>>,
    marks: BTreeMap<String, Vec<Mark>>,
    events: Vec<(f64, String, String)>,
    sensors: BTreeMap<String, Vec<(f64, f64)>>,
    times: Vec<f64>,
    end: f64,
    header_start_ms: Option<f64>,
    program: Option<String>,
    /// The tick period, from the header: titles name ticks with it, for
    /// `rpl debug --at TICK`.
    period_us: Option<f64>,
}

impl Trace {
    /// ` · tick N` for time `t_ms`, when the period is known.
    fn tick(&self, t_ms: f64) -> String {
        match self.period_us {
            Some(p) if p > 0.0 => format!(" · tick {}", (t_ms * 1000.0 / p).round() as u64),
            _ => String::new(),
        }
    }
}

fn read(jsonl: &str) -> Result<Trace, TimelineError> {
    let mut tr = Trace::default();
    let mut current: BTreeMap<String, (f64, String, String)> = BTreeMap::new();
    for (i, line) in jsonl.lines().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        let bad = |m: &str| TimelineError {
            line: i + 1,
            message: m.to_owned(),
        };
        let r: Json = serde_json::from_str(line).map_err(|e| bad(&format!("not JSON: {e}")))?;
        let kind = r
            .get("kind")
            .and_then(Json::as_str)
            .ok_or_else(|| bad("no `kind`"))?;
        if kind == "header" {
            tr.header_start_ms = r.get("start_us").and_then(Json::as_f64).map(|u| u / 1000.0);
            tr.program = r.get("program").and_then(Json::as_str).map(str::to_owned);
            tr.period_us = r.get("period_us").and_then(Json::as_f64);
            continue;
        }
        let t = r
            .get("t_ms")
            .and_then(Json::as_f64)
            .ok_or_else(|| bad("no `t_ms`"))?;
        tr.end = tr.end.max(t);
        let text = |k: &str| r.get(k).and_then(Json::as_str).map(str::to_owned);
        let lane = |tr: &mut Trace, b: &str| {
            if tr.lane_set.insert(b.to_owned()) {
                tr.lanes.push(b.to_owned());
            }
        };
        match kind {
            "state" => {
                let b =
                    text("behaviour").ok_or_else(|| bad("a state record without `behaviour`"))?;
                let to = text("to").ok_or_else(|| bad("a state record without `to`"))?;
                let mut why = text("reason").unwrap_or_default();
                if let Some(h) = text("held_by") {
                    why = format!("{why}, held by ${h}");
                }
                lane(&mut tr, &b);
                if let Some((since, state, was_why)) = current.remove(&b) {
                    if t >= since && state != "inactive" {
                        tr.intervals.entry(b.clone()).or_default().push(Interval {
                            from_ms: since,
                            to_ms: t,
                            state,
                            why: was_why,
                        });
                    }
                }
                if matches!(to.as_str(), "finished" | "quit" | "faulted") {
                    let kind = match to.as_str() {
                        "finished" => "finished",
                        "quit" => "quit",
                        _ => "faulted",
                    };
                    tr.marks.entry(b.clone()).or_default().push(Mark {
                        t,
                        kind,
                        title: format!("${b} {to} ({why})"),
                    });
                } else {
                    current.insert(b, (t, to, why));
                }
                tr.times.push(t);
            }
            "event" => {
                let e = text("event").unwrap_or_else(|| "?".to_owned());
                let src = text("source").unwrap_or_default();
                tr.events.push((t, e, src));
                tr.times.push(t);
            }
            "call" => {
                let Some(b) = text("behaviour") else { continue };
                let f = text("fn").unwrap_or_else(|| "?".to_owned());
                let args = r.get("args").map(Json::to_string).unwrap_or_default();
                let args = args.trim_start_matches('[').trim_end_matches(']');
                let hook = r.get("hook").and_then(Json::as_bool) == Some(true);
                let kind = if r.get("ticket").is_some() {
                    "async call"
                } else {
                    "call"
                };
                lane(&mut tr, &b);
                tr.marks.entry(b.clone()).or_default().push(Mark {
                    t,
                    kind,
                    title: format!("${b} {f}({args}){}", if hook { " in a hook" } else { "" }),
                });
            }
            "hook" => {
                let Some(b) = text("behaviour") else { continue };
                let h = text("hook").unwrap_or_default();
                lane(&mut tr, &b);
                tr.marks.entry(b.clone()).or_default().push(Mark {
                    t,
                    kind: "hook",
                    title: format!("${b} on {h}"),
                });
            }
            "sensor" => {
                let name = text("sensor").ok_or_else(|| bad("a sensor line without `sensor`"))?;
                let v = match r.get("value") {
                    Some(Json::Number(n)) => n.as_f64(),
                    Some(Json::Bool(b)) => Some(f64::from(u8::from(*b))),
                    _ => None,
                };
                if let Some(v) = v {
                    tr.sensors.entry(name).or_default().push((t, v));
                }
            }
            _ => {}
        }
    }
    for (b, (since, state, why)) in current {
        if state != "inactive" {
            tr.intervals.entry(b).or_default().push(Interval {
                from_ms: since,
                to_ms: tr.end.max(since),
                state,
                why,
            });
        }
    }
    tr.times.sort_by(f64::total_cmp);
    Ok(tr)
}

/// The stretches of time drawn, and where each is on the x axis.
struct Axis {
    /// (start ms, end ms, x0 px, px per ms).
    windows: Vec<(f64, f64, f64, f64)>,
    width: f64,
}

impl Axis {
    fn new(tr: &Trace, layout: Layout, plot_w: f64) -> Axis {
        let end = tr.end.max(1.0);
        let mut windows: Vec<(f64, f64)> = Vec::new();
        if layout == Layout::Proportional || tr.times.is_empty() {
            windows.push((0.0, end));
        } else {
            for &t in &tr.times {
                match windows.last_mut() {
                    Some(w) if t - w.1 <= FOLD_MS => w.1 = t,
                    _ => windows.push((t, t)),
                }
            }
            let fit = ((plot_w + BREAK_PX) / (MIN_WINDOW_PX + BREAK_PX))
                .floor()
                .max(1.0) as usize;
            while windows.len() > MAX_WINDOWS.min(fit) {
                // Close the narrowest gap.
                let (k, _) = windows
                    .windows(2)
                    .enumerate()
                    .map(|(k, w)| (k, w[1].0 - w[0].1))
                    .min_by(|a, b| a.1.total_cmp(&b.1))
                    .unwrap_or((0, 0.0));
                windows[k].1 = windows[k + 1].1;
                windows.remove(k + 1);
            }
            for w in &mut windows {
                w.0 = (w.0 - PAD_MS).max(0.0);
                w.1 = (w.1 + PAD_MS).min(end.max(w.0 + 1.0));
            }
        }
        // Widths proportional to the time drawn, none narrower than
        // MIN_WINDOW_PX: the scale is the same in every window that is not
        // at the minimum, so lengths compare by eye.
        let avail = plot_w - BREAK_PX * (windows.len() as f64 - 1.0);
        let lens: Vec<f64> = windows.iter().map(|w| (w.1 - w.0).max(1.0)).collect();
        let mut small = vec![false; lens.len()];
        let mut scale = 0.0;
        for _ in 0..=lens.len() {
            let fixed = small.iter().filter(|s| **s).count() as f64 * MIN_WINDOW_PX;
            let rest: f64 = lens
                .iter()
                .zip(&small)
                .filter(|(_, s)| !**s)
                .map(|(l, _)| l)
                .sum();
            scale = ((avail - fixed) / rest.max(1.0)).max(0.0);
            let mut changed = false;
            for (l, s) in lens.iter().zip(small.iter_mut()) {
                if !*s && l * scale < MIN_WINDOW_PX {
                    *s = true;
                    changed = true;
                }
            }
            if !changed {
                break;
            }
        }
        let mut x = 0.0;
        let mut out = Vec::new();
        for (w, (l, s)) in windows.iter().zip(lens.iter().zip(&small)) {
            let px = if *s { MIN_WINDOW_PX } else { l * scale };
            out.push((w.0, w.1, x, px / l));
            x += px + BREAK_PX;
        }
        Axis {
            windows: out,
            width: (x - BREAK_PX).max(MIN_WINDOW_PX),
        }
    }

    fn x(&self, t: f64) -> Option<f64> {
        self.windows
            .iter()
            .find(|w| t >= w.0 && t <= w.1)
            .map(|w| w.2 + (t - w.0) * w.3)
    }
}

/// A round tick step (ms) for `px_per_ms`, so that labels are at least
/// 80 px apart.
fn tick_step(px_per_ms: f64) -> f64 {
    const STEPS: [f64; 17] = [
        100.0, 200.0, 500.0, 1e3, 2e3, 5e3, 1e4, 15e3, 3e4, 6e4, 12e4, 3e5, 6e5, 9e5, 18e5, 36e5,
        72e5,
    ];
    STEPS
        .iter()
        .copied()
        .find(|s| s * px_per_ms >= 80.0)
        .unwrap_or(144e5)
}

/// Renders the trace in `jsonl` as an SVG document.
///
/// # Errors
/// A line that is not a JSON trace record, or a `--plot` sensor the trace
/// has no values of.
pub fn render(jsonl: &str, opts: &Options) -> Result<String, TimelineError> {
    let tr = read(jsonl)?;
    for p in &opts.plot {
        if !tr.sensors.contains_key(p) {
            let have: Vec<&str> = tr.sensors.keys().map(String::as_str).collect();
            return Err(TimelineError {
                line: 0,
                message: format!(
                    "no values of sensor `{p}` in the trace ({}); a trace written by `rpl run --trace` has every sensor's",
                    if have.is_empty() { "it has none".to_owned() } else { format!("it has: {}", have.join(", ")) }
                ),
            });
        }
    }
    let start_ms = opts.start_ms.or(tr.header_start_ms);
    let label = |t: f64, step: f64| match start_ms {
        Some(s) => {
            let c = ((s + t) / 1000.0).round() as i64;
            let (d, c) = (c / 86_400, c % 86_400);
            let day = if d > 0 {
                format!("+{d}d ")
            } else {
                String::new()
            };
            if step >= 60_000.0 {
                format!("{day}{:02}:{:02}", c / 3600, c / 60 % 60)
            } else {
                format!("{day}{:02}:{:02}:{:02}", c / 3600, c / 60 % 60, c % 60)
            }
        }
        None => span_text(t),
    };
    let exact = |t: f64| match start_ms {
        Some(s) => {
            let c = (s + t).round() as i64;
            let ms = c.rem_euclid(86_400_000);
            format!(
                "{:02}:{:02}:{:02}.{:03}",
                ms / 3_600_000,
                ms / 60_000 % 60,
                ms / 1000 % 60,
                ms % 1000
            )
        }
        None => format!("{:.3}s", t / 1000.0),
    };
    let left = 160.0;
    let right = 160.0;
    let axis = Axis::new(&tr, opts.layout, MAX_WIDTH - left - right);
    let plot_h = 64.0;
    let lane_h = 24.0;
    let legend_h = 56.0;
    let events_top = legend_h + opts.plot.len() as f64 * (plot_h + 12.0) + 8.0;
    let top = events_top + 56.0;
    let lanes_h = lane_h * tr.lanes.len().max(1) as f64;
    let axis_y = top + lanes_h + 6.0;
    let height = axis_y + 52.0;
    let width = left + axis.width + right;
    let mut o = String::new();
    let _ = writeln!(
        o,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{width:.0}" height="{height:.0}" viewBox="0 0 {width:.0} {height:.0}" font-family="Helvetica, Arial, sans-serif" font-size="12">"#
    );
    let _ = writeln!(o, r#"<rect width="100%" height="100%" fill="white"/>"#);
    let title = match &tr.program {
        Some(p) => format!("RPL timeline: {}", esc(p)),
        None => "RPL timeline".to_owned(),
    };
    let mode = match opts.layout {
        Layout::Folded => "quiet stretches folded",
        Layout::Proportional => "proportional",
    };
    let _ = writeln!(
        o,
        r##"<text x="10" y="20" font-size="15" font-weight="bold">{title}</text><text x="{:.0}" y="20" text-anchor="end" fill="#777777">{mode}</text>"##,
        width - 10.0
    );
    // Legend: every state and mark the lanes use.
    let mut lx = 10.0;
    let _ = writeln!(o, r#"<g class="legend">"#);
    for (s, c) in STATES {
        let _ = writeln!(
            o,
            r##"<rect x="{lx}" y="32" width="14" height="12" fill="{c}" stroke="#999999" stroke-width="0.5"/><text x="{}" y="43">{s}</text>"##,
            lx + 18.0
        );
        lx += 26.0 + 7.0 * s.len() as f64;
    }
    for (k, g, c) in MARKS {
        let _ = writeln!(
            o,
            r#"<text x="{lx}" y="43" fill="{c}">{g}</text><text x="{}" y="43">{k}</text>"#,
            lx + 12.0
        );
        lx += 24.0 + 7.0 * k.len() as f64;
    }
    let _ = writeln!(
        o,
        r##"<line x1="{lx}" y1="32" x2="{lx}" y2="44" stroke="#3366cc" stroke-dasharray="2,2"/><text x="{}" y="43">event</text></g>"##,
        lx + 5.0
    );
    // Breaks behind everything below the legend.
    for (k, w) in axis.windows.iter().enumerate() {
        if k + 1 < axis.windows.len() {
            let bx = left + w.2 + (w.1 - w.0) * w.3;
            let skipped = axis.windows[k + 1].0 - w.1;
            let _ = writeln!(
                o,
                r##"<rect class="break" x="{bx:.1}" y="{:.1}" width="{BREAK_PX}" height="{:.1}" fill="#f3f3f3"><title>{} folded</title></rect>"##,
                legend_h,
                axis_y - legend_h,
                esc(&span_text(skipped))
            );
        }
    }
    // Sensor plots.
    for (i, name) in opts.plot.iter().enumerate() {
        let pts = &tr.sensors[name];
        let y0 = legend_h + i as f64 * (plot_h + 12.0);
        let (lo, hi) = pts
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
                (a.min(p.1), b.max(p.1))
            });
        let span = if hi > lo { hi - lo } else { 1.0 };
        let y = |v: f64| y0 + plot_h - (v - lo) / span * plot_h;
        let _ = writeln!(
            o,
            r##"<g class="plot" data-sensor="{0}"><text x="{1}" y="{2:.1}" text-anchor="end" font-weight="bold">{0}</text><text x="{1}" y="{3:.1}" text-anchor="end" fill="#777777" font-size="10">{4} … {5}</text>"##,
            esc(name),
            left - 8.0,
            y0 + plot_h / 2.0,
            y0 + plot_h / 2.0 + 13.0,
            fmt_num(lo),
            fmt_num(hi)
        );
        let _ = writeln!(
            o,
            r##"<line x1="{left}" y1="{:.1}" x2="{:.1}" y2="{:.1}" stroke="#dddddd"/>"##,
            y0 + plot_h,
            left + axis.width,
            y0 + plot_h
        );
        // A step line (a sensor holds its value until the next one), one
        // polyline per window.
        for w in &axis.windows {
            let mut line = String::new();
            let before = pts.iter().rev().find(|p| p.0 < w.0).map(|p| p.1);
            let mut last = before;
            if let Some(v) = before {
                let _ = write!(line, "{:.1},{:.1} ", left + w.2, y(v));
            }
            for &(t, v) in pts.iter().filter(|p| p.0 >= w.0 && p.0 <= w.1) {
                let x = left + w.2 + (t - w.0) * w.3;
                if let Some(l) = last {
                    let _ = write!(line, "{x:.1},{:.1} ", y(l));
                }
                let _ = write!(line, "{x:.1},{:.1} ", y(v));
                last = Some(v);
            }
            if let Some(l) = last {
                let _ = write!(line, "{:.1},{:.1}", left + w.2 + (w.1 - w.0) * w.3, y(l));
            }
            if !line.trim().is_empty() {
                let _ = writeln!(
                    o,
                    r##"<polyline points="{}" fill="none" stroke="#6a3d9a" stroke-width="1.5"/>"##,
                    line.trim()
                );
            }
        }
        o.push_str("</g>\n");
    }
    // Events, staggered over four rows.
    for (i, (t, e, src)) in tr.events.iter().enumerate() {
        let Some(xe) = axis.x(*t) else { continue };
        let xe = left + xe;
        let ly = events_top + 10.0 + (i % 5) as f64 * 9.5;
        let _ = writeln!(
            o,
            r##"<g class="event"><line x1="{xe:.1}" y1="{ly}" x2="{xe:.1}" y2="{:.1}" stroke="#3366cc" stroke-width="1" stroke-dasharray="2,2"/><text x="{:.1}" y="{ly}" fill="#3366cc" font-size="9">@{}</text><title>@{} ({}) at {}{}</title></g>"##,
            top + lanes_h,
            xe + 2.0,
            esc(e),
            esc(e),
            esc(src),
            exact(*t),
            tr.tick(*t)
        );
    }
    // Lanes: labels on both sides, intervals, marks.
    for (i, b) in tr.lanes.iter().enumerate() {
        let y = top + i as f64 * lane_h;
        let _ = writeln!(
            o,
            r##"<g class="lane" data-behaviour="{0}"><text x="{1}" y="{2}" text-anchor="end">${0}</text><text x="{3}" y="{2}">${0}</text><line x1="{left}" y1="{4}" x2="{5}" y2="{4}" stroke="#eeeeee"/>"##,
            esc(b),
            left - 8.0,
            y + 16.0,
            left + axis.width + 8.0,
            y + lane_h,
            left + axis.width
        );
        for iv in tr.intervals.get(b).map(Vec::as_slice).unwrap_or(&[]) {
            for w in &axis.windows {
                let (a, z) = (iv.from_ms.max(w.0), iv.to_ms.min(w.1));
                if z < a || (z == a && iv.state != "running") {
                    continue;
                }
                let xa = left + w.2 + (a - w.0) * w.3;
                // Running is often shorter than a pixel: at least 2 px.
                let min = if iv.state == "running" { 2.0 } else { 0.5 };
                let wd = ((z - a) * w.3).max(min);
                let why = if iv.why.is_empty() {
                    String::new()
                } else {
                    format!(" ({})", iv.why)
                };
                let _ = writeln!(
                    o,
                    r##"<rect class="state {}" x="{xa:.1}" y="{:.1}" width="{wd:.1}" height="{:.1}" fill="{}"><title>${} {} {}–{}{}{}</title></rect>"##,
                    iv.state,
                    y + 4.0,
                    lane_h - 8.0,
                    state_colour(&iv.state),
                    esc(b),
                    iv.state,
                    exact(iv.from_ms),
                    exact(iv.to_ms),
                    esc(&why),
                    tr.tick(iv.from_ms)
                );
                // Why a behaviour is held, written on the bar when it fits.
                let cause = iv
                    .why
                    .strip_prefix("resource ")
                    .unwrap_or(&iv.why)
                    .replace(", held by", " held by");
                if matches!(iv.state.as_str(), "preempted" | "suspended")
                    && !cause.is_empty()
                    && wd >= 5.2 * cause.len() as f64 + 6.0
                {
                    let _ = writeln!(
                        o,
                        r#"<text class="cause" x="{:.1}" y="{:.1}" fill="white" font-size="9">{}</text>"#,
                        xa + 3.0,
                        y + 15.0,
                        esc(&cause)
                    );
                }
            }
        }
        for m in tr.marks.get(b).map(Vec::as_slice).unwrap_or(&[]) {
            let Some(x) = axis.x(m.t) else { continue };
            let (g, c) = mark(m.kind);
            let _ = writeln!(
                o,
                r#"<text class="mark {}" x="{:.1}" y="{:.1}" text-anchor="middle" fill="{c}" font-size="11">{g}<title>{} at {}{}</title></text>"#,
                m.kind.replace(' ', "-"),
                left + x,
                y + 16.0,
                esc(&m.title),
                exact(m.t),
                tr.tick(m.t)
            );
        }
        o.push_str("</g>\n");
    }
    // The axis: ticks at round steps in each window.
    let _ = writeln!(
        o,
        r##"<line x1="{left}" y1="{axis_y}" x2="{:.1}" y2="{axis_y}" stroke="#999999"/>"##,
        left + axis.width
    );
    for (k, w) in axis.windows.iter().enumerate() {
        // Each window's start, in clock time (staggered: windows can be
        // narrow), then round ticks inside it where they fit.
        if axis.windows.len() > 1 {
            let _ = writeln!(
                o,
                r##"<text class="window-start" x="{:.1}" y="{:.1}" fill="#333333" font-size="9">{}</text>"##,
                left + w.2,
                axis_y + 28.0 + (k % 2) as f64 * 10.0,
                label(w.0, 1000.0)
            );
        }
        let step = tick_step(w.3);
        let abs = |t: f64| start_ms.unwrap_or(0.0) + t;
        let mut t = ((abs(w.0) / step).ceil() * step) - start_ms.unwrap_or(0.0);
        let mut n = 0;
        let end_x = left + w.2 + (w.1 - w.0) * w.3;
        while t <= w.1 && n < 64 {
            let x = left + w.2 + (t - w.0) * w.3;
            // Too near the window's end, its label would run into the next
            // window's.
            if axis.windows.len() > 1 && x > end_x - 36.0 {
                break;
            }
            let _ = writeln!(
                o,
                r##"<line class="tick" x1="{x:.1}" y1="{axis_y}" x2="{x:.1}" y2="{:.1}" stroke="#999999"/><text x="{x:.1}" y="{:.1}" text-anchor="middle" fill="#555555" font-size="10">{}</text>"##,
                axis_y + 4.0,
                axis_y + 16.0,
                label(t, step)
            );
            t += step;
            n += 1;
        }
    }
    o.push_str("</svg>\n");
    Ok(o)
}

fn fmt_num(v: f64) -> String {
    if v.fract() == 0.0 && v.abs() < 1e12 {
        format!("{v:.0}")
    } else {
        format!("{v:.2}")
    }
}
