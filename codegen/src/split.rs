//! How the code generators split a large Tape into parts: consecutive runs of at most `chunk`
//! instructions, emitted as separate functions so that compilers (rustc/LLVM, C compilers, shader
//! compilers) stay fast on models of hundreds of thousands of instructions.
//!
//! A value computed in one part and read in a later one travels through a caller-owned work
//! array. Each part first loads every earlier value it reads ([`SplitPlan::loads`]) and only then
//! computes and stores its own; so a slot is free for reuse from the start of the last part that
//! reads it, and the work array holds only the values alive across a part boundary.

use ocp_cas::Tape;
use std::ops::Range;

/// The parts of one Tape and the work-array slot of every value that crosses parts.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SplitPlan {
    chunk: usize,
    n_ops: usize,
    /// Work-array slot of each instruction whose value a later part reads.
    pub slot: Vec<Option<usize>>,
    /// Length of the work array.
    pub slots: usize,
}

impl SplitPlan {
    /// Splits `tape` into parts of at most `chunk` instructions (one part, no slots, when it is
    /// not longer than that).
    pub fn new(tape: &Tape, chunk: usize) -> SplitPlan {
        let n_ops = tape.ops().len();
        let chunk = chunk.max(1);
        if n_ops <= chunk {
            return SplitPlan { chunk: n_ops.max(1), n_ops, slot: vec![None; n_ops], slots: 0 };
        }
        let base = tape.first_op_register() as usize;
        let mut last_use: Vec<Option<usize>> = vec![None; n_ops];
        for (i, op) in tape.ops().iter().enumerate() {
            let p = i / chunk;
            op.for_each_operand(|r| {
                let r = r as usize;
                if r >= base && (r - base) / chunk < p {
                    let l = &mut last_use[r - base];
                    *l = Some(l.map_or(p, |q: usize| q.max(p)));
                }
            });
        }
        let n_parts = n_ops.div_ceil(chunk);
        let mut release: Vec<Vec<usize>> = vec![Vec::new(); n_parts];
        let mut free: Vec<usize> = Vec::new();
        let mut slots = 0;
        let mut slot = vec![None; n_ops];
        for p in 0..n_parts {
            free.append(&mut release[p]);
            for i in p * chunk..((p + 1) * chunk).min(n_ops) {
                if let Some(last) = last_use[i] {
                    let s = free.pop().unwrap_or_else(|| {
                        slots += 1;
                        slots - 1
                    });
                    slot[i] = Some(s);
                    release[last].push(s);
                }
            }
        }
        SplitPlan { chunk, n_ops, slot, slots }
    }

    /// Whether there is more than one part.
    pub fn is_split(&self) -> bool {
        self.parts() > 1
    }

    /// Number of parts.
    pub fn parts(&self) -> usize {
        self.n_ops.div_ceil(self.chunk).max(1)
    }

    /// The part holding instruction `op`.
    pub fn part_of(&self, op: usize) -> usize {
        op / self.chunk
    }

    /// The instructions of part `part`.
    pub fn range(&self, part: usize) -> Range<usize> {
        (part * self.chunk).min(self.n_ops)..((part + 1) * self.chunk).min(self.n_ops)
    }

    /// Instructions of earlier parts that part `part` reads, ascending: load them from the work
    /// array before the part writes anything.
    pub fn loads(&self, tape: &Tape, part: usize) -> Vec<usize> {
        let base = tape.first_op_register() as usize;
        let range = self.range(part);
        let mut seen = std::collections::BTreeSet::new();
        for op in &tape.ops()[range.clone()] {
            op.for_each_operand(|r| {
                let r = r as usize;
                if r >= base && r - base < range.start {
                    seen.insert(r - base);
                }
            });
        }
        seen.into_iter().collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ocp_cas::Context;

    /// A chain x → x·x → … where every value is read by the next instruction and by the last
    /// one: values cross parts, slots are reused once dead, and loads name every earlier value.
    #[test]
    fn slots_cover_every_crossing_value_and_are_reused() {
        let mut c = Context::new();
        let x = c.symbol("x");
        let mut v = vec![x];
        for i in 0..12 {
            let s = c.sin(v[i]);
            v.push(c.add2(s, x));
        }
        let out = c.add2(v[12], v[3]);
        let tape = Tape::compile(&c, &[out], &[c.as_sym(x).unwrap()]).unwrap();
        let plan = SplitPlan::new(&tape, 4);
        assert!(plan.is_split());
        let base = tape.first_op_register() as usize;
        for p in 0..plan.parts() {
            for i in plan.loads(&tape, p) {
                assert!(plan.slot[i].is_some(), "value {i} read in part {p} has no slot");
                assert!(plan.part_of(i) < p);
            }
        }
        // Two values alive at one boundary never share a slot.
        for p in 1..plan.parts() {
            let live: Vec<usize> = (0..plan.range(p).start)
                .filter(|&i| (p..plan.parts()).any(|q| plan.loads(&tape, q).contains(&i)))
                .map(|i| plan.slot[i].unwrap())
                .collect();
            let mut dedup = live.clone();
            dedup.sort_unstable();
            dedup.dedup();
            assert_eq!(dedup.len(), live.len(), "slot clash at the start of part {p}");
        }
        assert!(plan.slots < tape.ops().len());
        assert!(base > 0);
        assert!(!SplitPlan::new(&tape, 1000).is_split());
    }
}
