//! `rpl build` and `rpl disasm` end to end.

use crate::common;
use common::{exited, rpl, succeeded, tmp};

#[test]
fn build_then_disasm_shows_source_names() {
    let out = tmp("ea.rplc");
    let o = rpl(&[
        "build",
        "examples/elder_assistant.rpl",
        "-o",
        out.to_str().expect("utf-8"),
    ]);
    succeeded(&o);
    let bytes = std::fs::read(&out).expect("module written");
    assert!(bytes.starts_with(b"RPLC"));
    assert!(
        bytes.len() < 4096,
        "the case study fits in a few KiB: {} bytes",
        bytes.len()
    );
    let o = rpl(&["disasm", out.to_str().expect("utf-8")]);
    assert_eq!(o.status.code(), Some(0));
    let text = String::from_utf8_lossy(&o.stdout);
    for want in [
        "$CheckTrash",
        "@BatteryLow.detector",
        "CallAsync",
        "<walk_to>",
        "s0 <battery>",
        "level 2 preempts [0, 1]",
    ] {
        assert!(text.contains(want), "disasm lacks {want:?}:\n{text}");
    }
}

#[test]
fn disasm_of_source_compiles_it_first() {
    let o = rpl(&["disasm", "tests/programs/ok/control_flow.rpl"]);
    assert_eq!(o.status.code(), Some(0));
    assert!(String::from_utf8_lossy(&o.stdout).contains("fn1 `fib`"));
}

#[test]
fn build_of_a_broken_program_exits_one() {
    let o = rpl(&[
        "build",
        "tests/programs/err/types.rpl",
        "-o",
        tmp("x.rplc").to_str().expect("utf-8"),
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("error[E0200]"));
}

#[test]
fn corrupt_modules_are_rejected_with_offset_and_rule() {
    let good = tmp("good.rplc");
    assert_eq!(
        rpl(&[
            "build",
            "tests/programs/ok/hooks.rpl",
            "-o",
            good.to_str().expect("utf-8")
        ])
        .status
        .code(),
        Some(0)
    );
    let bytes = std::fs::read(&good).expect("read");
    let cases: Vec<(Vec<u8>, &str)> = vec![
        (bytes[..bytes.len() / 2].to_vec(), "header says"),
        (b"not a module at all".to_vec(), "must start with `RPLC`"),
        (
            {
                let mut b = bytes.clone();
                let n = b.len() - 3;
                b[n] ^= 0x40;
                b
            },
            "checksum mismatch",
        ),
    ];
    for (i, (b, want)) in cases.iter().enumerate() {
        let p = tmp(&format!("bad{i}.rplc"));
        std::fs::write(&p, b).expect("write");
        let o = rpl(&["disasm", p.to_str().expect("utf-8")]);
        let e = exited(&o, 1);
        assert!(e.contains("offset ") && e.contains(want), "case {i}: {e}");
        assert!(!e.contains("panicked"));
    }
}

#[test]
fn strip_leaves_out_the_debug_information_and_runs_the_same() {
    let full = tmp("strip_full.rplc");
    let bare = tmp("strip_bare.rplc");
    let (f, b) = (full.to_str().expect("utf-8"), bare.to_str().expect("utf-8"));
    succeeded(&rpl(&["build", "examples/elder_assistant.rpl", "-o", f]));
    succeeded(&rpl(&[
        "build",
        "examples/elder_assistant.rpl",
        "--strip",
        "-o",
        b,
    ]));
    let (fb, bb) = (std::fs::read(&full).unwrap(), std::fs::read(&bare).unwrap());
    assert_eq!(fb[6], 1, "the full module flags its debug section");
    assert_eq!(bb[6], 0, "the stripped one has none");
    assert!(bb.len() < fb.len(), "{} against {}", bb.len(), fb.len());
    let listing = |m: &str| String::from_utf8_lossy(&rpl(&["disasm", m]).stdout).into_owned();
    let (lf, lb) = (listing(f), listing(b));
    assert!(lf.contains("local r0 `lap` int"), "{lf}");
    assert!(lf.contains("  L94 "), "line marks: {lf}");
    assert!(!lb.contains("local r") && !lb.contains("  L94 "), "{lb}");
    // The same run, record for record: debug information does not run.
    let run = |m: &str| {
        let trace = tmp(&format!("{}.jsonl", m.rsplit('/').next().unwrap_or(m)));
        let t = trace.to_str().expect("utf-8");
        succeeded(&rpl(&[
            "run",
            m,
            "--scenario",
            "examples/elder_assistant.toml",
            "--quiet",
            "--trace",
            t,
        ]));
        let text = std::fs::read_to_string(&trace).expect("trace written");
        // The header names the module file; the records follow it.
        text.lines().skip(1).map(str::to_owned).collect::<Vec<_>>()
    };
    let (tf, tb) = (run(f), run(b));
    assert!(tf.len() > 100, "{} records", tf.len());
    assert!(tf == tb, "the stripped module's trace differs");
}
