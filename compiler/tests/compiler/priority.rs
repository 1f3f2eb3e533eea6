//! Priority levels computed from rule relations.

use rpl_compiler::{check, Code};

const CASE_STUDY: &str = include_str!("../../../tests/programs/ok/case_study.rpl");

/// (event name, level) of every rule, in source order.
fn levels(src: &str) -> Vec<(String, u32)> {
    let c = check(src);
    assert!(!c.has_errors(), "{:?}", c.diagnostics);
    let syms = &c.analysis.symbols;
    c.analysis
        .rules
        .iter()
        .map(|r| (syms.events[r.event as usize].name.clone(), r.level))
        .collect()
}

#[test]
fn case_study_levels_order_help_above_battery_above_timers() {
    let l = levels(CASE_STUDY);
    let level_of = |e: &str| {
        let v: Vec<u32> = l.iter().filter(|(n, _)| n == e).map(|x| x.1).collect();
        assert!(!v.is_empty(), "no rule on {e}");
        assert!(
            v.windows(2).all(|w| w[0] == w[1]),
            "rules on {e} differ: {v:?}"
        );
        v[0]
    };
    let (help, battery) = (level_of("HelpVoice"), level_of("BatteryLow"));
    let (nine, hour) = (level_of("Every9AM"), level_of("EveryHour"));
    assert!(help > battery, "{l:?}");
    assert!(battery > nine && battery > hour, "{l:?}");
    assert_eq!(nine, hour);
    assert_eq!((help, battery, nine), (2, 1, 0));
}

#[test]
fn case_study_t4_preempts_the_timer_rules_but_not_itself() {
    let c = check(CASE_STUDY);
    let syms = &c.analysis.symbols;
    let t4 = c
        .analysis
        .rules
        .iter()
        .find(|r| syms.events[r.event as usize].name == "HelpVoice")
        .expect("T4");
    let mut preempted: Vec<&str> = t4
        .preempts
        .iter()
        .map(|&r| {
            syms.events[c.analysis.rules[r as usize].event as usize]
                .name
                .as_str()
        })
        .collect();
    preempted.sort();
    assert_eq!(preempted, vec!["Every9AM", "EveryHour"]);
    assert_eq!(
        c.warnings()
            .filter(|d| d.code == Code::SelfRelation)
            .count(),
        1
    );
}

#[test]
fn case_study_handler_tree_is_in_preorder() {
    let c = check(CASE_STUDY);
    let syms = &c.analysis.symbols;
    let t2 = &c.analysis.rules[1];
    let shape: Vec<(String, Option<u32>, u32)> = t2
        .handlers
        .iter()
        .map(|h| {
            (
                syms.events[h.event as usize].name.clone(),
                h.parent,
                h.depth,
            )
        })
        .collect();
    let expect = [
        ("EveryHour", None, 0),
        ("TrashChecked", Some(0), 1),
        ("ObstacleDetected", Some(1), 2),
        ("AvoidObstacleFinished", Some(1), 2),
        ("TrashFinished", Some(0), 1),
        ("ObstacleDetected", Some(4), 2),
        ("AvoidObstacleFinished", Some(4), 2),
        ("ObstacleDetected", Some(0), 1),
    ];
    let expect: Vec<(String, Option<u32>, u32)> = expect
        .iter()
        .map(|(e, p, d)| (e.to_string(), *p, *d))
        .collect();
    assert_eq!(shape, expect);
    // The module has the same tree, and every handler a static bound.
    let m = c.module.as_ref().expect("compiles");
    let rule = &m.rules[1];
    let tree: Vec<(u32, Option<u32>)> = rule.handlers.iter().map(|h| (h.event, h.parent)).collect();
    let want: Vec<(u32, Option<u32>)> = t2.handlers.iter().map(|h| (h.event, h.parent)).collect();
    assert_eq!(tree, want);
    assert!(rule
        .handlers
        .iter()
        .all(|h| m.funcs[h.func as usize].bound > 0));
}

#[test]
fn lower_and_higher_are_mirror_images() {
    let a = levels("@A; @B; #(<(B)) @A { } #@B { }");
    let b = levels("@A; @B; #@A { } #(>(A)) @B { }");
    assert_eq!(a, b);
    assert_eq!(a, vec![("A".into(), 0), ("B".into(), 1)]);
}

#[test]
fn levels_are_longest_paths() {
    // D > C > B > A and D > A directly: D is 3, not 1.
    let l = levels("@A; @B; @C; @D; #@A { } #(>(A)) @B { } #(>(B)) @C { } #(>(C, A)) @D { }");
    assert_eq!(l.iter().map(|x| x.1).collect::<Vec<_>>(), vec![0, 1, 2, 3]);
}

#[test]
fn unrelated_rules_share_level_zero() {
    let l = levels("@A; @B; #@A { } #@B { }");
    assert_eq!(l, vec![("A".into(), 0), ("B".into(), 0)]);
}

#[test]
fn a_relation_names_every_rule_on_its_event() {
    let l = levels("@A; @B; #@A { } #@A { } #(>(A)) @B { }");
    assert_eq!(l.iter().map(|x| x.1).collect::<Vec<_>>(), vec![0, 0, 1]);
}

#[test]
fn sibling_rules_on_one_event_may_be_ordered() {
    // The second rule on A is above the first: only the self edge drops.
    let c = check("@A; #@A { } #(>(A)) @A { }");
    let lv: Vec<u32> = c.analysis.rules.iter().map(|r| r.level).collect();
    assert_eq!(lv, vec![0, 1]);
    assert_eq!(c.warnings().count(), 1);
}

#[test]
fn a_cycle_is_reported_once_with_its_path() {
    let c = check("@A; @B; @C; #(>(B)) @A { } #(>(C)) @B { } #(>(A)) @C { }");
    let cycles: Vec<_> = c
        .errors()
        .filter(|d| d.code == Code::PriorityCycle)
        .collect();
    assert_eq!(cycles.len(), 1);
    assert!(
        cycles[0]
            .notes
            .iter()
            .any(|n| n.contains("@A > @B > @C > @A")),
        "{:?}",
        cycles[0].notes
    );
    // The primary span is @A's; @B and @C are labelled, each once, and @A
    // (the cycle's start and end) is not labelled again.
    let src = "@A; @B; @C; #(>(B)) @A { } #(>(C)) @B { } #(>(A)) @C { }";
    let labelled: Vec<&str> = cycles[0]
        .labels
        .iter()
        .map(|(s, _)| &src[s.start as usize..s.end as usize])
        .collect();
    assert_eq!(labelled, ["B", "C"], "{:?}", cycles[0].labels);
    assert_eq!(
        &src[cycles[0].span.start as usize..cycles[0].span.end as usize],
        "A"
    );
}

#[test]
fn deep_chains_do_not_recurse() {
    // 5000 rules in a chain: Tarjan and levelling are iterative.
    let mut src = String::new();
    for i in 0..5000 {
        src.push_str(&format!("@E{i};\n"));
    }
    src.push_str("#@E0 { }\n");
    for i in 1..5000 {
        src.push_str(&format!("#(>(E{})) @E{i} {{ }}\n", i - 1));
    }
    let c = check(&src);
    assert!(!c.has_errors());
    assert_eq!(c.analysis.rules.last().map(|r| r.level), Some(4999));
}

/// Hostile-input finding 6: 10,000 rules on one event and 10,000 rules
/// `>(S)` took 60 s and 456 MB, 20,000 of each over 300 s (an edge per
/// pair of rules, and a duplicate check per edge). The graph now goes
/// through one helper node per event and relation kind, so it is linear;
/// at this size a quadratic graph would make 4·10^8 edges.
#[test]
fn a_wide_priority_graph_is_linear() {
    let n = 20_000;
    let mut src = String::from("@S;\n");
    for i in 0..n {
        src += &format!("@T{i};\n#@S {{ }}\n#(>(S)) @T{i} {{ }}\n");
    }
    src += "#(>(T0, T1)) @Top { }\n@Top;\n";
    let started = std::time::Instant::now();
    let checked = rpl_compiler::check(&src);
    assert!(
        !checked.diagnostics.iter().any(|d| d.is_error()),
        "{:?}",
        checked.diagnostics.first()
    );
    let rules = &checked.analysis.rules;
    assert_eq!(rules.len(), 2 * n + 1);
    assert!(rules.iter().step_by(2).take(n).all(|r| r.level == 0));
    assert!(rules
        .iter()
        .skip(1)
        .step_by(2)
        .take(n)
        .all(|r| r.level == 1));
    assert_eq!(rules[2 * n].level, 2);
    // Not a timing assertion: a report for whoever sees it fail above.
    eprintln!("{} rules checked in {:?}", 2 * n + 1, started.elapsed());
}
