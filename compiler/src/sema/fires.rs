//! Which `fire` can run after another in one detector run. A run fires its
//! event once, so a second `fire` on the same path is ignored at run time;
//! that is almost always a mistake, so it is a warning (`W0421`).

use crate::ast::{Block, StmtKind};
use crate::span::Span;

/// The first `fire` in `body` that some path reaches with a `fire` behind
/// it.
pub fn second_fire(body: &Block) -> Option<Span> {
    let mut w = Walk { second: None };
    w.block(body, Some(0));
    w.second
}

struct Walk {
    second: Option<Span>,
}

impl Walk {
    /// Walks `b` entered with at most `cur` fires behind (`None`: not
    /// reached); returns the most fires behind on paths that fall through.
    fn block(&mut self, b: &Block, mut cur: Option<u8>) -> Option<u8> {
        for s in &b.stmts {
            let c = cur?;
            cur = match &s.kind {
                StmtKind::Fire(_) => {
                    if c >= 1 && self.second.is_none() {
                        self.second = Some(s.span);
                    }
                    Some((c + 1).min(2))
                }
                StmtKind::If { arms, els } => {
                    let mut out = match els {
                        Some(e) => self.block(e, Some(c)),
                        None => Some(c),
                    };
                    for (_, arm) in arms {
                        out = out.max(self.block(arm, Some(c)));
                    }
                    out
                }
                StmtKind::When { body, .. } => self.block(body, Some(c)).max(Some(c)),
                StmtKind::While { body, .. }
                | StmtKind::Loop(body)
                | StmtKind::For { body, .. } => {
                    // Twice round: a `fire` in the body can follow itself.
                    let once = self.block(body, Some(c));
                    let twice = self.block(body, once.max(Some(c)));
                    Some(c).max(once).max(twice)
                }
                StmtKind::Return(_) => None,
                _ => Some(c),
            };
        }
        cur
    }
}

#[cfg(test)]
mod tests {
    use super::second_fire;
    use crate::ast::{EventSource, Item};

    fn detector(src: &str) -> Option<String> {
        let full = format!("sensor s: int; @E [s] {{ {src} }}");
        let (p, d) = crate::parser::parse(&full);
        assert!(d.is_empty(), "{d:?}");
        let body = p
            .items
            .iter()
            .find_map(|i| match i {
                Item::Event(e) => match &e.source {
                    EventSource::Detector(b) => Some(b.clone()),
                    _ => None,
                },
                _ => None,
            })
            .expect("a detector");
        second_fire(&body).map(|sp| full[sp.start as usize..sp.end as usize].to_owned())
    }

    #[test]
    fn two_fires_in_sequence_or_in_two_whens_warn() {
        assert_eq!(detector("fire(); fire();").as_deref(), Some("fire();"));
        assert!(detector("when s > 1 { fire(); } when s > 2 { fire(); }").is_some());
        assert!(detector("if s > 1 { fire(); } fire();").is_some());
    }

    #[test]
    fn exclusive_fires_do_not_warn() {
        assert_eq!(detector("if s > 1 { fire(); } else { fire(); }"), None);
        assert_eq!(detector("if s > 1 { fire(); return; } fire();"), None);
        assert_eq!(detector("when s > 1 { fire(); }"), None);
        assert_eq!(
            detector("if s > 1 { fire(); } else if s > 0 { fire(); }"),
            None
        );
    }
}
