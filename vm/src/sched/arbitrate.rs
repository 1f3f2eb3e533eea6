//! Arbitration of resources and `>>` preemption, as a pure function of the
//! live behaviours' claims (spec/semantics.md §2.6).

use super::behaviour::Preempt;
use super::ids::{BehId, RuleId};
use std::cmp::Reverse;

/// What a live, not suspended behaviour asks of arbitration.
pub struct Claim<'a> {
    pub beh: BehId,
    pub level: u32,
    /// It holds its resources now (it goes before those that do not).
    pub holding: bool,
    pub join_seq: u64,
    pub uses: &'a [u32],
    /// The rules of the activations that own it.
    pub owners: &'a [RuleId],
}

/// A live `>>` rule and the rules it preempts.
pub struct Preemptor<'a> {
    pub rule: RuleId,
    pub preempts: &'a [u32],
}

/// Decides every claim: `None` runs (and holds all its resources), `Some`
/// is preempted, with the cause. `holder` is rewritten: resource to the
/// behaviour granted it.
///
/// In order of level (high first), then holders before the others, then
/// join order: a behaviour is preempted by a `>>` rule when every rule that
/// owns it is preempted by a live `>>` rule that does not own it itself;
/// otherwise it takes all its resources if all are free, else it is
/// preempted for the first one taken.
pub fn arbitrate(
    claims: &mut [Claim<'_>],
    preemptors: &[Preemptor<'_>],
    holder: &mut [Option<BehId>],
    out: &mut Vec<(BehId, Option<Preempt>)>,
) {
    claims.sort_unstable_by_key(|c| (Reverse(c.level), !c.holding, c.join_seq, c.beh));
    holder.fill(None);
    out.clear();
    for c in claims.iter() {
        if let Some(rule) = preempted_by(c.owners, preemptors) {
            out.push((c.beh, Some(Preempt::Rule(rule))));
            continue;
        }
        match c.uses.iter().find(|&&r| holder[r as usize].is_some()) {
            Some(&r) => out.push((
                c.beh,
                Some(Preempt::Resource {
                    resource: r,
                    holder: holder[r as usize].unwrap_or(c.beh),
                }),
            )),
            None => {
                for &r in c.uses {
                    holder[r as usize] = Some(c.beh);
                }
                out.push((c.beh, None));
            }
        }
    }
}

/// The `>>` rule that preempts a behaviour owned by `owners`, if every
/// owner is preempted by one that is not itself an owner: the first such
/// rule (by index) over the first owner.
pub fn preempted_by(owners: &[RuleId], preemptors: &[Preemptor<'_>]) -> Option<RuleId> {
    let over = |owner: RuleId| {
        preemptors
            .iter()
            .find(|p| !owners.contains(&p.rule) && p.preempts.contains(&owner.0))
            .map(|p| p.rule)
    };
    let first = over(*owners.first()?)?;
    owners[1..]
        .iter()
        .all(|&o| over(o).is_some())
        .then_some(first)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn claim<'a>(b: u32, level: u32, seq: u64, uses: &'a [u32], owners: &'a [RuleId]) -> Claim<'a> {
        Claim {
            beh: BehId(b),
            level,
            holding: false,
            join_seq: seq,
            uses,
            owners,
        }
    }

    #[test]
    fn level_then_join_order_takes_a_shared_resource() {
        let (o0, o1) = ([RuleId(0)], [RuleId(1)]);
        let mut claims = vec![claim(0, 0, 1, &[0], &o0), claim(1, 1, 2, &[0], &o1)];
        let mut holder = vec![None];
        let mut out = Vec::new();
        arbitrate(&mut claims, &[], &mut holder, &mut out);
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
        let o = [RuleId(0)];
        let mut a = claim(0, 0, 2, &[0], &o);
        a.holding = true;
        let mut claims = vec![claim(1, 0, 1, &[0], &o), a];
        let mut holder = vec![Some(BehId(0))];
        let mut out = Vec::new();
        arbitrate(&mut claims, &[], &mut holder, &mut out);
        assert_eq!(holder, vec![Some(BehId(0))]);
        assert_eq!(out[0], (BehId(0), None));
    }

    #[test]
    fn all_or_nothing_a_preempted_claim_holds_nothing() {
        let (o0, o1) = ([RuleId(0)], [RuleId(1)]);
        let mut claims = vec![claim(0, 1, 1, &[0], &o1), claim(1, 0, 2, &[1, 0], &o0)];
        let mut holder = vec![None, None];
        let mut out = Vec::new();
        arbitrate(&mut claims, &[], &mut holder, &mut out);
        assert_eq!(holder, vec![Some(BehId(0)), None]);
    }

    #[test]
    fn a_preemptor_never_preempts_what_it_owns() {
        let p = [Preemptor {
            rule: RuleId(1),
            preempts: &[0],
        }];
        assert_eq!(preempted_by(&[RuleId(0)], &p), Some(RuleId(1)));
        // Adopted by the preempting rule itself: it runs.
        assert_eq!(preempted_by(&[RuleId(0), RuleId(1)], &p), None);
        // Also owned by a rule the preemptor does not preempt: it runs.
        assert_eq!(preempted_by(&[RuleId(0), RuleId(2)], &p), None);
        let p2 = [
            Preemptor {
                rule: RuleId(1),
                preempts: &[0],
            },
            Preemptor {
                rule: RuleId(3),
                preempts: &[2],
            },
        ];
        assert_eq!(preempted_by(&[RuleId(0), RuleId(2)], &p2), Some(RuleId(1)));
        assert_eq!(preempted_by(&[], &p2), None);
    }
}
