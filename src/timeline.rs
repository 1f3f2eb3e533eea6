//! `rpl timeline`: a picture of what the behaviours did, from a JSONL trace.
//!
//! One lane per behaviour, coloured by state over virtual time, with the
//! events marked above the lanes. Long quiet stretches are folded into a
//! narrow break (labelled with the time they skip), so that a six-hour run
//! whose episodes last seconds stays readable.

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

struct Interval {
    from_ms: f64,
    to_ms: f64,
    state: String,
}

/// Quiet stretches longer than this are folded.
const FOLD_MS: f64 = 60_000.0;
/// Time shown around each episode.
const PAD_MS: f64 = 2_000.0;
/// Most windows drawn. Every lane draws its intervals in every window they
/// cross, so windows must be few for the picture to stay proportional to
/// the trace: past this, the shortest gaps are folded in as well.
const MAX_WINDOWS: usize = 48;

fn colour(state: &str) -> &'static str {
    match state {
        "running" => "#2e9d4f",
        "waiting" => "#a8d5b5",
        "suspended" => "#f0a030",
        "preempted" => "#d9534f",
        "faulted" => "#7b1f1f",
        _ => "#dddddd",
    }
}

fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// `1h02m05s`, `3.5s`.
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

/// Renders the trace in `jsonl` as an SVG document. `start_ms` is the clock
/// at tick 0, for the axis labels.
///
/// # Errors
/// A line that is not a JSON trace record.
pub fn render(jsonl: &str, start_ms: Option<f64>) -> Result<String, TimelineError> {
    let mut lanes: Vec<String> = Vec::new();
    let mut current: BTreeMap<String, (f64, String)> = BTreeMap::new();
    let mut intervals: BTreeMap<String, Vec<Interval>> = BTreeMap::new();
    let mut events: Vec<(f64, String)> = Vec::new();
    let mut times: Vec<f64> = Vec::new();
    let mut end = 0.0f64;
    for (i, line) in jsonl.lines().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        let bad = |m: &str| TimelineError {
            line: i + 1,
            message: m.to_owned(),
        };
        let r: Json = serde_json::from_str(line).map_err(|e| bad(&format!("not JSON: {e}")))?;
        let t = r
            .get("t_ms")
            .and_then(Json::as_f64)
            .ok_or_else(|| bad("no `t_ms`"))?;
        let kind = r
            .get("kind")
            .and_then(Json::as_str)
            .ok_or_else(|| bad("no `kind`"))?;
        end = end.max(t);
        match kind {
            "state" => {
                let b = r
                    .get("behaviour")
                    .and_then(Json::as_str)
                    .ok_or_else(|| bad("a state record without `behaviour`"))?
                    .to_owned();
                let to = r
                    .get("to")
                    .and_then(Json::as_str)
                    .ok_or_else(|| bad("a state record without `to`"))?
                    .to_owned();
                if !lanes.contains(&b) {
                    lanes.push(b.clone());
                }
                if let Some((since, state)) = current.remove(&b) {
                    // Only live states are drawn: a lane is empty while its
                    // behaviour is inactive, finished, quit or faulted.
                    let live = matches!(
                        state.as_str(),
                        "running" | "waiting" | "suspended" | "preempted"
                    );
                    if t > since && live {
                        intervals.entry(b.clone()).or_default().push(Interval {
                            from_ms: since,
                            to_ms: t,
                            state,
                        });
                    }
                }
                current.insert(b, (t, to));
                times.push(t);
            }
            "event" => {
                let e = r.get("event").and_then(Json::as_str).unwrap_or("?");
                events.push((t, e.to_owned()));
                times.push(t);
            }
            _ => {}
        }
    }
    for (b, (since, state)) in current {
        let live = matches!(
            state.as_str(),
            "running" | "waiting" | "suspended" | "preempted"
        );
        let to = if live { end.max(since + 1.0) } else { since };
        if to > since {
            intervals.entry(b).or_default().push(Interval {
                from_ms: since,
                to_ms: to,
                state,
            });
        }
    }
    times.sort_by(f64::total_cmp);
    // Episodes: runs of activity with gaps under FOLD_MS.
    let mut windows: Vec<(f64, f64)> = Vec::new();
    for &t in &times {
        match windows.last_mut() {
            Some(w) if t - w.1 <= FOLD_MS => w.1 = t,
            _ => windows.push((t, t)),
        }
    }
    if windows.len() > MAX_WINDOWS {
        // Keep the MAX_WINDOWS - 1 widest gaps as breaks; close the others.
        let mut gaps: Vec<f64> = windows.windows(2).map(|w| w[1].0 - w[0].1).collect();
        gaps.sort_by(|a, b| b.total_cmp(a));
        let keep = gaps[MAX_WINDOWS - 2];
        let mut merged: Vec<(f64, f64)> = Vec::with_capacity(MAX_WINDOWS);
        for w in windows {
            let full = merged.len() >= MAX_WINDOWS;
            match merged.last_mut() {
                Some(m) if w.0 - m.1 < keep || full => m.1 = w.1,
                _ => merged.push(w),
            }
        }
        windows = merged;
    }
    if windows.is_empty() {
        windows.push((0.0, end.max(1.0)));
    }
    for w in &mut windows {
        w.0 = (w.0 - PAD_MS).max(0.0);
        w.1 += PAD_MS;
    }
    // Layout: each window gets width by its length (at least 160 px), and
    // breaks between them 40 px.
    let total_ms: f64 = windows.iter().map(|w| w.1 - w.0).sum();
    let plot = 1200.0f64;
    let brk = 40.0f64;
    let avail = (plot - brk * (windows.len() as f64 - 1.0)).max(200.0);
    let mut xs: Vec<(f64, f64, f64)> = Vec::new(); // (x0, scale px/ms, window start)
    let mut x = 0.0;
    for w in &windows {
        let width = (avail * (w.1 - w.0) / total_ms.max(1.0)).max(160.0);
        xs.push((x, width / (w.1 - w.0).max(1.0), w.0));
        x += width + brk;
    }
    let plot_w = x - brk;
    let to_x = |t: f64| -> Option<f64> {
        windows
            .iter()
            .zip(&xs)
            .find(|(w, _)| t >= w.0 && t <= w.1)
            .map(|(_, (x0, s, w0))| x0 + (t - w0) * s)
    };
    let left = 170.0;
    let lane_h = 26.0;
    let top = 90.0;
    let height = top + lane_h * lanes.len() as f64 + 70.0;
    let width = left + plot_w + 30.0;
    let mut o = String::new();
    let _ = writeln!(
        o,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{width:.0}" height="{height:.0}" viewBox="0 0 {width:.0} {height:.0}" font-family="Helvetica, Arial, sans-serif" font-size="12">"#
    );
    let _ = writeln!(o, r#"<rect width="100%" height="100%" fill="white"/>"#);
    let _ = writeln!(
        o,
        r#"<text x="10" y="20" font-size="15" font-weight="bold">RPL timeline</text>"#
    );
    // Legend.
    for (i, s) in ["running", "waiting", "suspended", "preempted", "faulted"]
        .iter()
        .enumerate()
    {
        let lx = 170.0 + i as f64 * 110.0;
        let _ = writeln!(
            o,
            r#"<rect x="{lx}" y="10" width="14" height="12" fill="{}"/><text x="{}" y="21">{s}</text>"#,
            colour(s),
            lx + 18.0
        );
    }
    // Lanes.
    for (i, b) in lanes.iter().enumerate() {
        let y = top + i as f64 * lane_h;
        let _ = writeln!(
            o,
            r##"<text x="{}" y="{}" text-anchor="end">${}</text>"##,
            left - 8.0,
            y + 16.0,
            esc(b)
        );
        let _ = writeln!(
            o,
            r##"<line x1="{left}" y1="{}" x2="{}" y2="{}" stroke="#eeeeee"/>"##,
            y + lane_h,
            left + plot_w,
            y + lane_h
        );
        for iv in intervals.get(b).map(Vec::as_slice).unwrap_or(&[]) {
            // Clip each interval to the windows it crosses.
            for (w, (x0, s, w0)) in windows.iter().zip(&xs) {
                let (a, z) = (iv.from_ms.max(w.0), iv.to_ms.min(w.1));
                if z <= a {
                    continue;
                }
                let xa = left + x0 + (a - w0) * s;
                let wd = ((z - a) * s).max(1.0);
                let _ = writeln!(
                    o,
                    r#"<rect x="{xa:.1}" y="{:.1}" width="{wd:.1}" height="{:.1}" fill="{}"><title>${} {} {}–{}</title></rect>"#,
                    y + 4.0,
                    lane_h - 8.0,
                    colour(&iv.state),
                    esc(b),
                    iv.state,
                    span_text(iv.from_ms),
                    span_text(iv.to_ms)
                );
            }
        }
    }
    // Breaks and the time axis.
    let axis_y = top + lane_h * lanes.len() as f64 + 8.0;
    let label = |t: f64| match start_ms {
        Some(s) => {
            let c = ((s + t) / 1000.0).round() as i64 % 86_400;
            format!("{:02}:{:02}:{:02}", c / 3600, c / 60 % 60, c % 60)
        }
        None => span_text(t),
    };
    for (k, (w, (x0, _, _))) in windows.iter().zip(&xs).enumerate() {
        let xa = left + x0;
        let _ = writeln!(
            o,
            r##"<text x="{xa:.1}" y="{:.1}" fill="#555555">{}</text>"##,
            axis_y + 14.0,
            label(w.0)
        );
        if k + 1 < windows.len() {
            let bx = xa + (w.1 - w.0) * xs[k].1;
            let skipped = windows[k + 1].0 - w.1;
            let _ = writeln!(
                o,
                r##"<rect x="{:.1}" y="{}" width="{brk}" height="{:.1}" fill="#f6f6f6"/>"##,
                bx,
                top - 10.0,
                lane_h * lanes.len() as f64 + 10.0
            );
            let _ = writeln!(
                o,
                r##"<text x="{:.1}" y="{:.1}" text-anchor="middle" fill="#888888" font-size="10">{}</text>"##,
                bx + brk / 2.0,
                axis_y + 28.0,
                esc(&format!("… {} …", span_text(skipped)))
            );
        }
    }
    // Events, staggered over four rows so that labels collide less.
    for (i, (t, e)) in events.iter().enumerate() {
        let Some(xe) = to_x(*t) else { continue };
        let xe = left + xe;
        let row = (i % 4) as f64;
        let ly = 36.0 + row * 12.0;
        let _ = writeln!(
            o,
            r##"<line x1="{xe:.1}" y1="{ly}" x2="{xe:.1}" y2="{:.1}" stroke="#3366cc" stroke-width="1" stroke-dasharray="2,2"/>"##,
            top + lane_h * lanes.len() as f64
        );
        let _ = writeln!(
            o,
            r##"<text x="{:.1}" y="{ly}" fill="#3366cc" font-size="11">@{}<title>@{} at {}</title></text>"##,
            xe + 2.0,
            esc(e),
            esc(e),
            label(*t)
        );
    }
    o.push_str("</svg>\n");
    Ok(o)
}

impl std::error::Error for TimelineError {}
