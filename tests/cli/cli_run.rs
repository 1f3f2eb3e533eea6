//! `rpl run` end to end, and scenario errors.

use crate::common;
use common::{
    exited, program_files, recorded, replays, rpl, run_on, run_traced, succeeded, tmp, written,
};

#[test]
fn the_case_study_runs_on_its_scenario() {
    let trace = tmp("ea.jsonl");
    let o = rpl(&[
        "run",
        "examples/elder_assistant.rpl",
        "--trace",
        trace.to_str().expect("utf-8"),
    ]);
    let out = String::from_utf8_lossy(&o.stdout);
    let err = exited(&o, 0);
    // The readable trace: clock, then what happened, in order.
    let wanted = [
        "09:00:00.000  @Every9AM  timer",
        "09:00:00.000  $RemindTakeDrug inactive -> running  (join by Every9AM)",
        "09:59:10.000  @TrashChecked  detector",
        "09:59:10.000  $CheckTrash running -> suspended  (suspend by EveryHour)",
        "09:59:12.000  rule #1 @EveryHour/@TrashChecked/@ObstacleDetected: entered",
        "09:59:17.020  $CheckTrash suspended -> running  (resume by EveryHour)",
        "$CheckTrash waiting -> preempted  (resource legs held by $BatteryCharging)",
        "13:59:05.000  $CheckTrash waiting -> preempted  (preempted by HelpVoice)",
    ];
    let mut rest = &out[..];
    for w in wanted {
        let at = rest
            .find(w)
            .unwrap_or_else(|| panic!("missing or out of order: {w}\n{out}"));
        rest = &rest[at + w.len()..];
    }
    assert!(err.contains("summary: 8640000 ticks"), "{err}");
    let jsonl = std::fs::read_to_string(&trace).expect("trace written");
    let header: serde_json::Value =
        serde_json::from_str(jsonl.lines().next().expect("a first line")).expect("JSON");
    assert_eq!(header["kind"], "header", "the file opens with its header");
    for line in jsonl.lines().skip(1) {
        let v: serde_json::Value = serde_json::from_str(line).expect("every line is JSON");
        for k in ["tick", "t_ms", "kind"] {
            assert!(v.get(k).is_some(), "{line} lacks {k}");
        }
    }
    assert!(jsonl.lines().count() > 100);
}

#[test]
fn runs_are_deterministic_and_rplc_runs_like_rpl() {
    let a = tmp("a.jsonl");
    let b = tmp("b.jsonl");
    let module = tmp("ea.rplc");
    assert_eq!(
        rpl(&[
            "build",
            "examples/elder_assistant.rpl",
            "-o",
            module.to_str().expect("utf-8")
        ])
        .status
        .code(),
        Some(0)
    );
    assert_eq!(
        rpl(&[
            "run",
            "examples/elder_assistant.rpl",
            "--quiet",
            "--trace",
            a.to_str().expect("utf-8")
        ])
        .status
        .code(),
        Some(0)
    );
    let o = rpl(&[
        "run",
        module.to_str().expect("utf-8"),
        "--scenario",
        "examples/elder_assistant.toml",
        "--quiet",
        "--trace",
        b.to_str().expect("utf-8"),
    ]);
    succeeded(&o);
    // The same records after the header, which names the program file.
    let body = |p: &std::path::Path| {
        let t = std::fs::read_to_string(p).expect("trace");
        t.split_once('\n')
            .map(|x| x.1.to_owned())
            .unwrap_or_default()
    };
    assert_eq!(body(&a), body(&b), "same program, same inputs, same trace");
}

#[test]
fn scenario_errors_name_file_key_and_line() {
    let cases = [
        (
            "[run]\nperiod = \"10ms\"\nspeed = 2\n",
            "3: `run.speed`: unknown key",
        ),
        (
            "[sensors]\nbatery = 1.0\n",
            "2: `sensors.batery`: the program has no sensor `batery`",
        ),
        (
            "[sensors]\nbattery = \"full\"\n",
            "2: `sensors.battery`: expected a float, found string",
        ),
        (
            "[run]\nfor = \"2 hours\"\n",
            "2: `run.for`: `2 hours` is not a duration",
        ),
        (
            "[run]\nstart = \"25:00\"\n",
            "2: `run.start`: `25:00` is not a time of day",
        ),
        (
            "\n[[at]]\nt = \"1s\"\nemit = \"Nope\"\n",
            "4: `at[0].emit`: the program has no event `@Nope`",
        ),
        // The line of the key, not of its table's header: in the second
        // [[at]], in an inline table, in a record's field, in a list.
        (
            "[[at]]\nt = \"1s\"\nset = { battery = 1.0 }\n\n[[at]]\nt = \"2s\"\n\nset = { battery = 0.5, obstacle = 3 }\n",
            "8: `at[1].set.obstacle`: expected a bool, found integer",
        ),
        (
            "[[at]]\nt = \"1s\"\nset = {\n  battery = \"low\"\n}\n",
            "4: `at[0].set.battery`: expected a float, found string",
        ),
        (
            "[externs.walk_to]\ntakes = \"1s\"\nreturns = [\n  true,\n  3,\n]\n",
            "5: `externs.walk_to.returns[1]`: expected a bool, found integer",
        ),
        (
            "[limits]\nthreads = 4\n\nbudget = 0\n",
            "4: `limits.budget`: must be a positive integer",
        ),
        (
            "[[ramp]]\nsensor = \"battery\"\nfrom = 1.0\nto = 0.5\nstart = \"2s\"\nend = \"1s\"\n",
            "6: `ramp[0].end`: ends before it starts",
        ),
        (
            "[[at]]\nt = \"1s\"\nemit = \"HelpVoice\"\n",
            "`at[0].args`: `@HelpVoice` carries 1 value(s), 0 given",
        ),
        (
            "[[ramp]]\nsensor = \"obstacle\"\nfrom = 0\nto = 1\nstart = \"0s\"\nend = \"1s\"\n",
            "only float sensors ramp",
        ),
        (
            "[externs.say]\ntakes = \"1s\"\n",
            "`externs.say.takes`: `say` is not async",
        ),
        (
            "[externs.fly]\nreturns = true\n",
            "the program has no extern `fly`",
        ),
        ("[run\nperiod = 1\n", "1: not valid TOML"),
        ("[weather]\nrain = true\n", "`weather`: unknown key"),
    ];
    for (i, (text, want)) in cases.iter().enumerate() {
        let p = tmp(&format!("bad{i}.toml"));
        std::fs::write(&p, text).expect("write");
        let o = rpl(&[
            "run",
            "examples/elder_assistant.rpl",
            "--scenario",
            p.to_str().expect("utf-8"),
            "--quiet",
        ]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "case {i}: {err}");
        assert!(
            err.contains(&format!("bad{i}.toml:")),
            "case {i} names no file: {err}"
        );
        assert!(err.contains(want), "case {i}: expected {want:?} in:\n{err}");
        assert!(!err.contains("panicked"));
    }
}

#[test]
fn user_errors_exit_with_one_clear_line() {
    let o = rpl(&["run", "missing.rpl"]);
    assert_eq!(o.status.code(), Some(2));
    let o = rpl(&["run", "examples/elder_assistant.rpl", "--for", "soon"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--for `soon` is not a duration"));
    let o = rpl(&[
        "run",
        "examples/elder_assistant.rpl",
        "--ticks",
        "5",
        "--for",
        "1s",
    ]);
    assert_eq!(o.status.code(), Some(2));
    let o = rpl(&["run", "tests/programs/err/types.rpl"]);
    assert_eq!(o.status.code(), Some(1));
}

#[test]
fn no_scenario_uses_the_defaults() {
    let o = rpl(&[
        "run",
        "tests/programs/ok/rules.rpl",
        "--ticks",
        "20",
        "--quiet",
    ]);
    let err = exited(&o, 0);
    assert!(err.contains("with no scenario: 20 ticks of 10 ms"), "{err}");
}

#[test]
fn a_record_replays_identically_and_a_tampered_one_diverges() {
    let (rec, _) = recorded(
        "ea.rec",
        &["examples/elder_assistant.rpl", "--quiet", "--for", "70min"],
    );
    let err = replays(&rec);
    assert!(err.contains("replay identical: 420000 ticks"), "{err}");
    // The trash the camera saw at 09:59:10 is gone from the recorded inputs.
    let text = std::fs::read_to_string(&rec).expect("read");
    let tampered = text.replacen(
        r#""sensors":[[2,{"i":1}]]"#,
        r#""sensors":[[2,{"i":0}]]"#,
        1,
    );
    assert_ne!(text, tampered, "the record holds the trash sensor change");
    let bad = tmp("tampered.rec");
    std::fs::write(&bad, tampered).expect("write");
    let o = rpl(&["replay", bad.to_str().expect("utf-8")]);
    let err = exited(&o, 1);
    assert!(err.contains("the replay diverges at tick 361000"), "{err}");
    assert!(
        err.contains("TrashChecked"),
        "the first divergence is the missing event: {err}"
    );
    let o = rpl(&["replay", "examples/elder_assistant.toml"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("line 1: not JSON"));
}

#[test]
fn tick_stats_records_count_instructions_within_the_budget() {
    let trace = tmp("stats.jsonl");
    let o = rpl(&[
        "run",
        "examples/priorities.rpl",
        "--quiet",
        "--tick-stats",
        "--trace",
        trace.to_str().expect("utf-8"),
    ]);
    assert_eq!(o.status.code(), Some(0));
    let text = std::fs::read_to_string(&trace).expect("trace");
    let stats: Vec<serde_json::Value> = text
        .lines()
        .map(|l| serde_json::from_str::<serde_json::Value>(l).expect("json"))
        .filter(|v| v["kind"] == "tick_stats")
        .collect();
    assert_eq!(stats.len(), 1000, "one per tick");
    for s in &stats {
        let used = s["instructions"].as_u64().expect("instructions");
        assert_eq!(
            used + s["budget_left"].as_u64().expect("budget_left"),
            100_000
        );
        assert_eq!(s["skipped"], 0);
    }
    assert!(stats.iter().any(|s| s["threads_run"].as_u64() > Some(0)));
}

/// A record keeps the trace settings: a run with `--tick-stats` replays
/// identically (it diverged at tick 0 when the header did not say so).
#[test]
fn a_record_made_with_tick_stats_replays_identically() {
    let (rec, text) = recorded(
        "stats.rec",
        &["examples/timers.rpl", "--quiet", "--tick-stats"],
    );
    assert!(
        text.contains("tick_stats"),
        "the record holds tick_stats records"
    );
    replays(&rec);
}

/// `t_ms` has one format for a whole run: three decimals on every record
/// when the period is not a whole number of milliseconds. Floats read back
/// as floats, bit for bit, however large.
#[test]
fn jsonl_numbers_have_one_format_and_floats_read_back_exactly() {
    let (o, text) = run_traced(
        "numbers",
        "extern fn show(x: float); @T every 1ms; #@T { show(1e301); show(0.1 + 0.2); show(-2.5e-7); }",
        "[run]\nperiod = \"1.5ms\"\nticks = 4\n",
        &["--quiet"],
    );
    succeeded(&o);
    assert!(text.contains("\"t_ms\":3.000,"), "{text}");
    assert!(text.contains("\"t_ms\":4.500,"), "{text}");
    assert!(!text.contains("\"t_ms\":3,"), "{text}");
    let mut floats = Vec::new();
    for line in text.lines() {
        let v: serde_json::Value = serde_json::from_str(line).expect("JSON");
        if v["kind"] == "call" {
            let x = &v["args"][0];
            assert!(x.is_f64(), "{line}: a float must read as a float");
            floats.push(x.as_f64().expect("f64").to_bits());
        }
    }
    let want = [1e301f64, 0.1 + 0.2, -2.5e-7].map(f64::to_bits);
    assert_eq!(&floats[..3], &want, "{text}");
}

/// The readable trace prints float arguments exactly (the shortest text
/// that reads back to the same bits), never rounded.
#[test]
fn the_readable_trace_prints_floats_exactly() {
    let o = run_on(
        "readable",
        "sensor v: float; @V [v] (x: float) { fire(v); }",
        "[run]\nticks = 2\n[sensors]\nv = 0.22999999999999998\n",
        &["--color", "never"],
    );
    let out = succeeded(&o);
    assert!(out.contains("@V(0.22999999999999998)"), "{out}");
}

/// `[limits]` in the scenario and the flags of the same names raise or
/// lower the VM's limits; a flag overrides the file; the record keeps them,
/// so the run replays.
#[test]
fn limits_come_from_the_scenario_and_the_flags() {
    let prog = written(
        "l.rpl",
        "var n: int = 0; @Go; $A { loop { n += 1; } } $B { loop { n += 1; } } $C { loop { n += 1; } }\n\
         #@Go { join $A; join $B; join $C; }",
    );
    let sc = tmp("l.toml");
    let scenario = |limits: &str| {
        std::fs::write(
            &sc,
            format!("[run]\nticks = 3\n{limits}\n[[at]]\nt = \"0s\"\nemit = \"Go\"\n"),
        )
        .expect("write");
    };
    let run = |extra: &[&str]| {
        let trace = tmp("l.jsonl");
        let mut a = vec![
            "run",
            prog.to_str().expect("utf-8"),
            "--scenario",
            sc.to_str().expect("utf-8"),
            "--quiet",
            "--tick-stats",
            "--trace",
            trace.to_str().expect("utf-8"),
        ];
        a.extend_from_slice(extra);
        let o = rpl(&a);
        let stats: Vec<serde_json::Value> = std::fs::read_to_string(&trace)
            .unwrap_or_default()
            .lines()
            .map(|l| serde_json::from_str::<serde_json::Value>(l).expect("JSON"))
            .filter(|v| v["kind"] == "tick_stats")
            .collect();
        let _ = std::fs::remove_file(&trace);
        (o, stats)
    };
    // Two threads for three behaviours: refused, with the limit named.
    scenario("[limits]\nthreads = 2");
    let (o, _) = run(&[]);
    let err = exited(&o, 1);
    assert!(err.contains("behaviours") && err.contains('2'), "{err}");
    // The flag overrides the file.
    let (o, stats) = run(&["--threads", "3"]);
    succeeded(&o);
    // Default slice and budget: each spins a 10 000-instruction slice.
    assert_eq!(stats[0]["instructions"], 30_000);
    assert_eq!(stats[0]["skipped"], 0);
    // Budget and slice: 3 behaviours spinning, 2 run, 1 skipped.
    scenario("[limits]\nbudget = 600\nslice = 300");
    let (o, stats) = run(&[]);
    succeeded(&o);
    assert_eq!(stats[1]["instructions"], 600);
    assert_eq!(stats[1]["threads_run"], 2);
    assert_eq!(stats[1]["skipped"], 1);
    let (_, stats) = run(&["--budget", "900"]);
    assert_eq!(stats[1]["threads_run"], 3);
    // Bad keys and values name the key and its line.
    scenario("[limits]\nthreads = 0");
    let (o, _) = run(&[]);
    let err = exited(&o, 1);
    assert!(
        err.contains(":4: `limits.threads`: must be a positive integer"),
        "{err}"
    );
    scenario("[limits]\nthread = 5");
    let (o, _) = run(&[]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("`limits.thread`: unknown key (limits takes threads, budget"),
        "{err}"
    );
    let (o, _) = run(&["--budget", "0"]);
    assert_eq!(
        o.status.code(),
        Some(2),
        "a zero budget is refused by the flag parser"
    );
    // The record keeps the limits: it replays.
    scenario("[limits]\nbudget = 600\nslice = 300\nthreads = 3");
    let rec = tmp("l.rec");
    let (o, _) = run(&["--record", rec.to_str().expect("utf-8")]);
    succeeded(&o);
    replays(&rec);
}

/// What the run lost or delayed is in the summary: a timer shorter than the
/// tick is warned about before the run, and the summary names the rule
/// that ignored occurrences, the periodic rule that overran, the
/// behaviour the budget skipped and the one that spent its slice.
#[test]
fn the_summary_accounts_for_ignored_starved_and_long_running() {
    let (prog, sc) = program_files(
        "accounting",
        "var n: int = 0; @Go; @Fast every 3ms; @Slow every 20ms;\n\
         $Spin { loop { n += 1; } } $Share { loop { n += 1; } } $Starved { loop { n += 1; } }\n\
         $Nap { wait 50ms; }\n\
         #@Go { join $Spin; join $Share; join $Starved; }\n\
         #@Slow { join $Nap; }\n\
         #@Fast { }",
        "[run]\nticks = 30\n[limits]\nbudget = 100\nslice = 60\n[[at]]\nt = \"0s\"\nemit = \"Go\"\n",
    );
    let o = rpl(&[
        "run",
        prog.to_str().expect("utf-8"),
        "--scenario",
        sc.to_str().expect("utf-8"),
        "--quiet",
    ]);
    let err = exited(&o, 0);
    let warning = err.find("warning: `@Fast` every 3ms is shorter than the tick period (10ms)");
    let summary = err.find("summary:");
    assert!(warning.is_some() && warning < summary, "{err}");
    for line in [
        "occurrences ignored while the rule was live: #1 @Slow (",
        "periodic rules whose activation outlived their period: #1 @Slow (",
        "behaviours the tick budget skipped: $Starved (30 ticks)",
        "behaviours that spent their whole slice tick after tick: $Spin (30 consecutive ticks)",
    ] {
        assert!(err.contains(line), "missing `{line}` in:\n{err}");
    }
    assert!(!err.contains("$Share ("), "{err}");
}

/// Hostile-input finding 8: the CLI never overwrites its inputs, never
/// panics when stderr or stdout is a closed pipe, reports a stdout it could
/// not write, and shows a program's control characters escaped.
#[test]
fn the_cli_protects_its_inputs_and_its_terminal() {
    use std::process::{Command, Stdio};
    let src = "@Go; $B { log(\"\\u{1b}[2J red \\r\"); loop { wait 10ms; log(\"tick\"); } } #@Go { join $B; }";
    let (prog, sc) = program_files(
        "cli-hostile",
        src,
        "[run]\nticks = 300\n[[at]]\nt = \"0s\"\nemit = \"Go\"\n",
    );
    let p = prog.to_str().expect("utf-8");
    let s = sc.to_str().expect("utf-8");
    // --trace, --record or -o naming an input: refused, the input intact.
    for args in [
        vec!["run", p, "--scenario", s, "--trace", p],
        vec!["run", p, "--scenario", s, "--record", s],
        vec!["build", p, "-o", p],
    ] {
        let o = rpl(&args);
        assert_eq!(o.status.code(), Some(2), "{args:?}");
        assert!(String::from_utf8_lossy(&o.stderr).contains("choose another output"));
        assert_eq!(std::fs::read_to_string(&prog).expect("read"), src);
    }
    // The log line's escape sequence is shown escaped.
    let o = rpl(&["run", p, "--scenario", s]);
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.contains(r"log: \u{1b}[2J red \u{d}"), "{out}");
    assert!(!out.contains('\u{1b}'), "a raw escape reached the terminal");
    // stdout and stderr closed by the reader: no panic (exit 101), and the
    // lost stdout is an error exit.
    let mut child = Command::new(env!("CARGO_BIN_EXE_rpl"))
        .args(["run", p, "--scenario", s])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn");
    drop(child.stdout.take());
    drop(child.stderr.take());
    let status = child.wait().expect("wait");
    assert_eq!(status.code(), Some(2), "{status:?}");
}

/// Hostile-input finding 7: a record whose header lies (`budget -1`, ticks
/// 1e18) made `rpl replay` run for ever, and a record cut short replayed
/// as "identical". Every header field is checked, a record ends with an
/// `end` line that must agree with it, and `mark` lines every 2^20 ticks
/// bound the work by what the file holds.
#[test]
fn lying_or_cut_records_are_refused_with_their_line() {
    let (_, good) = recorded(
        "r.jsonl",
        &["examples/priorities.rpl", "--ticks", "300", "--quiet"],
    );
    assert!(good.trim_end().ends_with(r#""ticks":300}"#) || good.contains(r#""kind":"end""#));
    let replay = |text: &str| {
        let p = tmp("x.jsonl");
        std::fs::write(&p, text).expect("write");
        let o = rpl(&["replay", p.to_str().expect("utf-8")]);
        (
            o.status.code(),
            String::from_utf8_lossy(&o.stderr).into_owned(),
        )
    };
    assert_eq!(replay(&good).0, Some(0));
    let mut lines: Vec<&str> = good.lines().collect();
    let last = lines.pop().expect("end line");
    assert!(last.contains(r#""kind":"end""#), "{last}");
    // Cut short: no end line.
    let (code, err) = replay(&(lines.join("\n") + "\n"));
    assert_eq!(code, Some(1), "{err}");
    assert!(err.contains("cut short"), "{err}");
    // A header that lies.
    let header = lines[0];
    for (from, to, why) in [
        (
            r#""budget":100000"#,
            r#""budget":-1"#,
            "`budget` must be at least 1",
        ),
        (
            r#""ticks":300"#,
            r#""ticks":1000000000000000000"#,
            "does not fit in virtual time",
        ),
        (r#""ticks":300"#, r#""ticks":3000000"#, "the end line 300"),
        // Issue 32, item 8: a budget of 10^18 made the replay run on
        // forever; the header's limits are capped as the flags are.
        (
            r#""budget":100000"#,
            r#""budget":1000000000000000000"#,
            "`budget` must be from 1 to 100000000",
        ),
        (
            r#""string_bytes":1048576"#,
            r#""string_bytes":1000000000000000"#,
            "`string_bytes` must be from 1 to",
        ),
    ] {
        assert!(header.contains(from), "{header}");
        let text = good.replacen(from, to, 1);
        let (code, err) = replay(&text);
        assert_eq!(code, Some(1), "{why}: {err}");
        assert!(err.contains(why), "{why}: {err}");
    }
    // Header and end line agree on many ticks, but the marks are missing.
    let text = good
        .replacen(r#""ticks":300"#, r#""ticks":3000000"#, 1)
        .replace(
            r#""tick":300,"ticks":300"#,
            r#""tick":3000000,"ticks":3000000"#,
        );
    let (code, err) = replay(&text);
    assert_eq!(code, Some(1), "{err}");
    assert!(err.contains("`mark` lines"), "{err}");
}

/// Virtual time that overflows (a huge `ticks` in a scenario) is an error
/// naming the key, not a debug-build panic or a clock that freezes.
#[test]
fn a_run_longer_than_virtual_time_is_refused_at_its_key() {
    let sc = written(
        "h.toml",
        "[run]\nperiod = \"10ms\"\nticks = 9223372036854775807\n",
    );
    let o = rpl(&[
        "run",
        "examples/priorities.rpl",
        "--scenario",
        sc.to_str().expect("utf-8"),
        "--quiet",
    ]);
    let err = exited(&o, 1);
    assert!(err.contains("does not fit in virtual time"), "{err}");
    assert!(err.contains(":3"), "the line of `ticks`: {err}");
}

/// Hostile-input finding 6 (scenarios): inline `at = [{…}, …]` arrays were
/// parsed quadratically (each entry searched the file for its header from
/// the start). 20,000 inline entries now parse and run.
#[test]
fn a_long_inline_at_array_parses() {
    let entries: Vec<String> = (0..20_000)
        .map(|i| format!("{{ t = \"{}ms\", emit = \"Go\" }}", i * 10))
        .collect();
    let (prog, sc) = program_files(
        "inline-at",
        "@Go; #@Go { }",
        &format!("at = [\n{}\n]\n[run]\nticks = 20000\n", entries.join(",\n")),
    );
    let o = rpl(&[
        "run",
        prog.to_str().expect("utf-8"),
        "--scenario",
        sc.to_str().expect("utf-8"),
        "--quiet",
    ]);
    let err = exited(&o, 0);
    assert!(err.contains("20000 events"), "{err}");
}

#[test]
fn random_is_seeded_recorded_and_replayed() {
    let src = tmp("dice.rpl");
    std::fs::write(
        &src,
        "@Roll every 1s;\n$Dice { log(format(\"{:.6}\", random())); }\n#@Roll { join $Dice; }\n",
    )
    .expect("write");
    let run = |seed: &str, extra: &[&str]| {
        let mut args = vec![
            "run",
            src.to_str().expect("utf-8"),
            "--for",
            "5s",
            "--color",
            "never",
            "--seed",
            seed,
        ];
        args.extend_from_slice(extra);
        let o = rpl(&args);
        succeeded(&o);
        String::from_utf8_lossy(&o.stdout)
            .lines()
            .filter(|l| l.contains("log:"))
            .map(str::to_owned)
            .collect::<Vec<_>>()
    };
    let a = run("7", &[]);
    assert_eq!(a.len(), 4, "{a:?}"); // at 1 s, 2 s, 3 s and 4 s of a 5 s run
    assert_eq!(a, run("7", &[]), "the same seed draws the same numbers");
    assert_ne!(a, run("8", &[]), "another seed draws others");
    let values: Vec<f64> = a
        .iter()
        .map(|l| l.rsplit(' ').next().unwrap().parse().unwrap())
        .collect();
    assert!(values.iter().all(|v| (0.0..1.0).contains(v)), "{values:?}");
    // The record keeps the seed: its replay draws the same numbers.
    let rec = tmp("dice.rec");
    run("7", &["--record", rec.to_str().expect("utf-8")]);
    assert!(std::fs::read_to_string(&rec)
        .unwrap()
        .lines()
        .next()
        .unwrap()
        .contains("\"seed\":7"));
    replays(&rec);
}

#[test]
fn wait_until_or_gives_up_at_its_deadline() {
    let scenario = written("dock.toml", "[run]\nfor = \"20s\"\n[[at]]\nt = \"1s\"\nemit = \"Go\"\n[[at]]\nt = \"6s\"\nset = { docked = true }\n");
    let o = rpl(&[
        "run",
        "tests/programs/ok/deadlines.rpl",
        "--scenario",
        scenario.to_str().expect("utf-8"),
        "--color",
        "never",
    ]);
    let out = succeeded(&o);
    // Joined at 1 s: the first wait gives up 3 s later; the second ends
    // when the dock reports, well before its 10 s.
    assert!(
        out.contains("00:00:04.000  $Dock say(\"gave up after 3s\")"),
        "{out}"
    );
    assert!(
        out.contains("00:00:06.000  $Dock say(\"docked at 00:00:06\")"),
        "{out}"
    );
}

#[test]
fn scripted_failures_are_recorded_and_replay_identically() {
    let prog = tmp("fails.rpl");
    std::fs::write(
        &prog,
        "@Ask(n: int);\nextern fn ask(n: int) -> int;\nextern async fn go(x: float) -> bool;\n\
         $Asker(n: int) { log(\"ask\", ask(n)); let ok = go(float(n)); log(\"went\", ok); }\n\
         #@Ask(n) { join $Asker(n); }\n",
    )
    .expect("write");
    let sc = tmp("fails.toml");
    std::fs::write(
        &sc,
        "[run]\nperiod = \"100ms\"\nfor = \"20s\"\n\
         [externs.ask]\nreturns = [1, 2]\nfail_calls = [2]\nfailure = \"no answer\"\n\
         [externs.go]\ntakes_per_unit = \"1s\"\nreturns = true\n\
         [[externs.go.when]]\nargs = [3.0]\nfails = \"stuck\"\n\
         [[at]]\nt = \"0s\"\nemit = \"Ask\"\nargs = [1]\n\
         [[at]]\nt = \"5s\"\nemit = \"Ask\"\nargs = [2]\n\
         [[at]]\nt = \"10s\"\nemit = \"Ask\"\nargs = [3]\n\
         [[at]]\nt = \"30s\"\nemit = \"Ask\"\nargs = [4]\n",
    )
    .expect("write");
    let rec = tmp("fails.rec");
    let o = rpl(&[
        "run",
        prog.to_str().expect("utf-8"),
        "--scenario",
        sc.to_str().expect("utf-8"),
        "--record",
        rec.to_str().expect("utf-8"),
    ]);
    let out = String::from_utf8_lossy(&o.stdout);
    let err = exited(&o, 0);
    assert!(out.contains("no answer"), "the sync failure faults:\n{out}");
    assert!(out.contains("stuck"), "the async failure faults:\n{out}");
    // The entry at 30 s never happens in a 20 s run: a warning with its line.
    assert!(
        err.contains("fails.toml:27: `at[3]` at 30s comes after the end of the run (200 ticks of 100ms): it never happens"),
        "{err}"
    );
    let text = std::fs::read_to_string(&rec).expect("read");
    assert!(text.contains(r#"{"error":"no answer"}"#), "{text}");
    assert!(text.contains(r#"{"error":"stuck"}"#), "{text}");
    let err = replays(&rec);
    assert!(err.contains("replay identical: 200 ticks"), "{err}");
}

#[test]
fn the_summary_counts_in_english() {
    let o = run_on(
        "english",
        "@Bad;\n#@Bad { let a = 1 / 0; }\n",
        "[run]\nticks = 3\n[[at]]\nt = \"0s\"\nemit = \"Bad\"\n",
        &[],
    );
    let out = String::from_utf8_lossy(&o.stdout);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains(", 1 fault, "), "{err}");
    assert!(err.contains("behaviours: none;"), "{err}");
    // Faults name the handler in the source's words, not `#0.0@Bad`.
    assert!(
        out.contains("division by zero in the handler of @Bad in rule #0 at line 2"),
        "{out}"
    );
    assert!(!out.contains("#0.0@Bad"), "{out}");
}

#[test]
fn the_readable_trace_shows_days_microseconds_and_who_logged() {
    // A 30 h run: lines past midnight carry the day.
    let o = run_on(
        "days",
        "@Tick every 10h;\n$L { log(\"tick\"); }\n#@Tick { join $L; }\n",
        "[run]\nperiod = \"1s\"\nfor = \"30h\"\nstart = \"20:00\"\n",
        &[],
    );
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.contains("+1d 06:00:00.000  @Tick  timer"), "{out}");
    assert!(out.contains("+1d 16:00:00.000  @Tick  timer"), "{out}");
    assert!(out.contains("$L log: tick"), "{out}");
    // A 1.5 ms period: 4.5 ms is shown to the microsecond.
    let o = run_on(
        "micros",
        "@Go;\n$W { wait 4ms; log(\"late\"); }\n#@Go { join $W; }\n",
        "[run]\nperiod = \"1500us\"\nticks = 6\n[[at]]\nt = \"0s\"\nemit = \"Go\"\n",
        &[],
    );
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.contains("00:00:00.004500  $W log: late"), "{out}");
}

#[test]
fn logs_name_their_handler_or_hook() {
    let (o, t) = run_traced(
        "hooklog",
        "@Go;\n@Stop;\n$W { loop { wait 10ms; } } on quit { log(\"bye\"); }\n#@Go { join $W; log(\"joined\"); }\n#@Stop { quit $W; }\n",
        "[run]\nticks = 5\n[[at]]\nt = \"0s\"\nemit = \"Go\"\n[[at]]\nt = \"20ms\"\nemit = \"Stop\"\n",
        &[],
    );
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.contains("00:00:00.000  #0 @Go log: joined"), "{out}");
    assert!(
        out.contains("00:00:00.020  $W log: bye  (in a hook)"),
        "{out}"
    );
    assert!(
        t.contains(r#""kind":"call","rule":0,"handler":0,"fn":"log","args":["joined"]"#),
        "{t}"
    );
    assert!(
        t.contains(r#""kind":"call","behaviour":"W","fn":"log","args":["bye"],"hook":true"#),
        "{t}"
    );
}

/// `--trace-mcap` in the default build (no zenoh): records at their ticks'
/// log times from the scenario's `[run] date` and `start`, one channel per
/// kind, and `log` lines as `foxglove.Log` on `/rpl/log`.
#[test]
fn an_offline_mcap_trace_is_dated_and_logs_are_foxglove_logs() {
    let (p, s) = program_files(
        "mcapdate",
        "@Tick every 1s;\n$Say { log(\"tick\"); }\n#@Tick { join $Say; }\n",
        "[run]\ndate = \"2026-12-24\"\nstart = \"09:30\"\nfor = \"3s\"\n",
    );
    let out = tmp("mcapdate.mcap");
    let o = rpl(&[
        "run",
        p.to_str().unwrap(),
        "--scenario",
        s.to_str().unwrap(),
        "--quiet",
        "--trace-mcap",
        out.to_str().unwrap(),
    ]);
    succeeded(&o);
    let bytes = std::fs::read(&out).unwrap();
    let msgs: Vec<(String, String, u64, String)> = mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(|m| {
            let m = m.unwrap();
            let schema = m.channel.schema.as_ref().unwrap().name.clone();
            (
                m.channel.topic.clone(),
                schema,
                m.log_time,
                String::from_utf8(m.data.to_vec()).unwrap(),
            )
        })
        .collect();
    // 2026-12-24 is day 20,811 of the Unix epoch; 09:30 is 34,200 s in.
    let day0 = (20_811u64 * 86_400 + 34_200) * 1_000_000_000;
    assert!(
        msgs.iter().all(|m| m.2 >= day0),
        "stamped from the scenario's date"
    );
    let logs: Vec<&(String, String, u64, String)> =
        msgs.iter().filter(|m| m.0 == "/rpl/log").collect();
    assert_eq!(logs.len(), 2, "at 1 s and 2 s: {msgs:#?}");
    assert_eq!(logs[0].1, "foxglove.Log");
    assert_eq!(logs[0].2, day0 + 1_000_000_000);
    let log: serde_json::Value = serde_json::from_str(&logs[0].3).unwrap();
    assert_eq!(log["message"], "tick");
    assert_eq!(log["level"], 2);
    assert_eq!(log["name"], "Say");
    assert_eq!(log["timestamp"]["sec"], day0 / 1_000_000_000 + 1);
    assert!(msgs
        .iter()
        .any(|m| m.0 == "/rpl/event" && m.1 == "rpl.trace.event"));
    // A date that is not one is an error with its key.
    let (p2, s2) = program_files(
        "baddate",
        "@Tick every 1s;\n",
        "[run]\ndate = \"2026-02-30\"\n",
    );
    let o = rpl(&[
        "run",
        p2.to_str().unwrap(),
        "--scenario",
        s2.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_ne!(o.status.code(), Some(0));
    assert!(
        err.contains("run.date") && err.contains("`2026-02-30` is not a date"),
        "{err}"
    );
}

/// Issue 32, item 7: `--trace-mcap` never overwrites an input, and a full
/// disk is an error (exit 2), not a panic in the MCAP writer's drop.
#[test]
fn trace_mcap_refuses_inputs_and_survives_a_full_disk() {
    let (p, s) = program_files(
        "mcapguard",
        "@Tick every 1s;\n$Say { log(\"tick\"); }\n#@Tick { join $Say; }\n",
        "[run]\nfor = \"3s\"\n",
    );
    let before = std::fs::read(&p).unwrap();
    for input in [&p, &s] {
        let o = rpl(&[
            "run",
            p.to_str().unwrap(),
            "--scenario",
            s.to_str().unwrap(),
            "--trace-mcap",
            input.to_str().unwrap(),
        ]);
        let err = exited(&o, 2);
        assert!(err.contains("is an input of this run"), "{err}");
    }
    assert_eq!(
        std::fs::read(&p).unwrap(),
        before,
        "the program is untouched"
    );
    if std::path::Path::new("/dev/full").exists() {
        let o = rpl(&[
            "run",
            p.to_str().unwrap(),
            "--scenario",
            s.to_str().unwrap(),
            "--quiet",
            "--trace-mcap",
            "/dev/full",
        ]);
        let err = exited(&o, 2);
        assert!(err.contains("cannot write the MCAP trace"), "{err}");
        assert!(!err.contains("panicked"), "{err}");
    }
}

/// Issue 32, item 8: `--ticks` past what virtual time holds is refused, as
/// `[run] ticks` is.
#[test]
fn ticks_past_virtual_time_are_refused() {
    let o = rpl(&[
        "run",
        "examples/elder_assistant.rpl",
        "--ticks",
        "922337203685478",
    ]);
    let err = exited(&o, 2);
    assert!(err.contains("does not fit in virtual time"), "{err}");
}
