//! Arbitration of resources and `>>` preemption, as a pure function of the
//! live behaviours' claims (spec/semantics.md §2.6).
#[allow(unused_imports)]
use crate::prelude::*;

use super::behaviour::Preempt;
use super::ids::{ActId, BehId, RuleId};
use core::cmp::Reverse;

/// What a live, not suspended behaviour asks of arbitration.
#[derive(Clone, Copy, Debug)]
pub struct Claim {
    pub beh: BehId,
    pub level: u32,
    /// It holds its resources now (it goes before those that do not).
    pub holding: bool,
    pub join_seq: u64,
}

/// What arbitration reads of the program and the behaviours.
pub trait Facts {
    /// The resources behaviour `b` uses.
    fn uses(&self, b: BehId) -> &[u32];
    /// The activations that own `b`.
    fn owners(&self, b: BehId) -> &[ActId];
    /// The rules `>>` rule `r` preempts.
    fn preempts(&self, r: RuleId) -> &[u32];
}

/// Decides every claim: `None` runs (and holds all its resources), `Some`
/// is preempted, with the cause. `holder` is rewritten: resource to the
/// behaviour granted it. `preemptors` are the live `>>` rules.
///
/// In order of level (high first), then holders before the others, then
/// join order: a behaviour is preempted by a `>>` rule when every rule that
/// owns it is preempted by a live `>>` rule that does not own it itself;
/// otherwise it takes all its resources if all are free, else it is
/// preempted for the first one taken.
pub fn arbitrate(
    claims: &mut [Claim],
    preemptors: &[RuleId],
    facts: &impl Facts,
    holder: &mut [Option<BehId>],
    out: &mut Vec<(BehId, Option<Preempt>)>,
) {
    claims.sort_unstable_by_key(|c| (Reverse(c.level), !c.holding, c.join_seq, c.beh));
    holder.fill(None);
    out.clear();
    for c in claims.iter() {
        if let Some(rule) = preempted_by(facts.owners(c.beh), preemptors, facts) {
            out.push((c.beh, Some(Preempt::Rule(rule))));
            continue;
        }
        let uses = facts.uses(c.beh);
        match uses.iter().find(|&&r| holder[r as usize].is_some()) {
            Some(&r) => out.push((
                c.beh,
                Some(Preempt::Resource {
                    resource: r,
                    holder: holder[r as usize].unwrap_or(c.beh),
                }),
            )),
            None => {
                for &r in uses {
                    holder[r as usize] = Some(c.beh);
                }
                out.push((c.beh, None));
            }
        }
    }
}

/// The `>>` rule that preempts a behaviour owned by `owners`, if every
/// owner is preempted by a live one that is not itself an owner: the first
/// such rule (by index) over the first owner.
pub fn preempted_by(owners: &[ActId], preemptors: &[RuleId], facts: &impl Facts) -> Option<RuleId> {
    if preemptors.is_empty() {
        return None;
    }
    let over = |owner: RuleId| {
        preemptors
            .iter()
            .copied()
            .find(|&p| !owners.iter().any(|a| a.rule == p) && facts.preempts(p).contains(&owner.0))
    };
    let first = over(owners.first()?.rule)?;
    owners[1..]
        .iter()
        .all(|a| over(a.rule).is_some())
        .then_some(first)
}

#[cfg(test)]
mod tests {
    use super::*;
    #[allow(unused_imports)]
    use crate::prelude::*;

    /// Behaviour i uses `uses[i]` and is owned by `owners[i]`; rule r
    /// preempts `preempts[r]`.
    struct T {
        uses: Vec<Vec<u32>>,
        owners: Vec<Vec<ActId>>,
        preempts: Vec<Vec<u32>>,
    }

    impl Facts for T {
        fn uses(&self, b: BehId) -> &[u32] {
            &self.uses[b.ix()]
        }
        fn owners(&self, b: BehId) -> &[ActId] {
            &self.owners[b.ix()]
        }
        fn preempts(&self, r: RuleId) -> &[u32] {
            &self.preempts[r.ix()]
        }
    }

    fn act(r: u32) -> ActId {
        ActId {
            rule: RuleId(r),
            serial: u64::from(r) + 1,
            slot: 0,
        }
    }

    fn claim(b: u32, level: u32, seq: u64) -> Claim {
        Claim {
            beh: BehId(b),
            level,
            holding: false,
            join_seq: seq,
        }
    }

    #[test]
    fn level_then_join_order_takes_a_shared_resource() {
        let t = T {
            uses: vec![vec![0], vec![0]],
            owners: vec![vec![act(0)], vec![act(1)]],
            preempts: vec![vec![], vec![]],
        };
        let mut claims = vec![claim(0, 0, 1), claim(1, 1, 2)];
        let mut holder = vec![None];
        let mut out = Vec::new();
        arbitrate(&mut claims, &[], &t, &mut holder, &mut out);
        assert_eq!(holder, vec![Some(BehId(1))]);
        assert_eq!(
            out,
            vec![
                (BehId(1), None),
                (
                    BehId(0),
                    Some(Preempt::Resource {
                        resource: 0,
                        holder: BehId(1)
                    })
                )
            ]
        );
    }

    #[test]
    fn a_holder_keeps_its_resource_against_an_equal_level() {
        let t = T {
            uses: vec![vec![0], vec![0]],
            owners: vec![vec![act(0)], vec![act(0)]],
            preempts: vec![vec![]],
        };
        let mut a = claim(0, 0, 2);
        a.holding = true;
        let mut claims = vec![claim(1, 0, 1), a];
        let mut holder = vec![Some(BehId(0))];
        let mut out = Vec::new();
        arbitrate(&mut claims, &[], &t, &mut holder, &mut out);
        assert_eq!(holder, vec![Some(BehId(0))]);
        assert_eq!(out[0], (BehId(0), None));
    }

    #[test]
    fn all_or_nothing_a_preempted_claim_holds_nothing() {
        let t = T {
            uses: vec![vec![0], vec![1, 0]],
            owners: vec![vec![act(1)], vec![act(0)]],
            preempts: vec![vec![], vec![]],
        };
        let mut claims = vec![claim(0, 1, 1), claim(1, 0, 2)];
        let mut holder = vec![None, None];
        let mut out = Vec::new();
        arbitrate(&mut claims, &[], &t, &mut holder, &mut out);
        assert_eq!(holder, vec![Some(BehId(0)), None]);
    }

    #[test]
    fn a_preemptor_never_preempts_what_it_owns() {
        let t = T {
            uses: vec![],
            owners: vec![],
            preempts: vec![vec![], vec![0], vec![], vec![2]],
        };
        let p = [RuleId(1)];
        assert_eq!(preempted_by(&[act(0)], &p, &t), Some(RuleId(1)));
        // Adopted by the preempting rule itself: it runs.
        assert_eq!(preempted_by(&[act(0), act(1)], &p, &t), None);
        // Also owned by a rule the preemptor does not preempt: it runs.
        assert_eq!(preempted_by(&[act(0), act(2)], &p, &t), None);
        let p2 = [RuleId(1), RuleId(3)];
        assert_eq!(preempted_by(&[act(0), act(2)], &p2, &t), Some(RuleId(1)));
        assert_eq!(preempted_by(&[], &p2, &t), None);
        assert_eq!(preempted_by(&[act(0)], &[], &t), None);
    }
}
