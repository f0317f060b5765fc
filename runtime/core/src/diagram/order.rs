//! Execution order inside a task: signal flow first (a block runs after every block whose
//! output it reads directly), ties broken by block name, as REXYGEN does. Inputs declared
//! without feedthrough (delays such as `LPBRK`) do not order their block, which is how a
//! feedback loop is broken; a loop without such a block is an algebraic loop and an error.

use std::cmp::Reverse;
use std::collections::BinaryHeap;

/// Topological order of `names.len()` nodes under `edges` (`from` before `to`), smallest name
/// first among the ready ones. `Err(cycle)` lists the nodes of one cycle in flow order.
pub fn execution_order(names: &[&str], edges: &[(usize, usize)]) -> Result<Vec<usize>, Vec<usize>> {
    let n = names.len();
    let mut indeg = vec![0usize; n];
    let mut succ: Vec<Vec<usize>> = vec![Vec::new(); n];
    for &(a, b) in edges {
        succ[a].push(b);
        indeg[b] += 1;
    }
    let mut ready: BinaryHeap<Reverse<(&str, usize)>> =
        (0..n).filter(|&i| indeg[i] == 0).map(|i| Reverse((names[i], i))).collect();
    let mut order = Vec::with_capacity(n);
    while let Some(Reverse((_, i))) = ready.pop() {
        order.push(i);
        for &j in &succ[i] {
            indeg[j] -= 1;
            if indeg[j] == 0 {
                ready.push(Reverse((names[j], j)));
            }
        }
    }
    if order.len() == n {
        return Ok(order);
    }
    // Every node left has a predecessor that is also left: walk predecessors until one repeats.
    let left: Vec<bool> = (0..n).map(|i| indeg[i] > 0).collect();
    let start = (0..n).filter(|&i| left[i]).min_by_key(|&i| names[i]).unwrap_or(0);
    let mut path = vec![start];
    let mut seen = vec![usize::MAX; n];
    seen[start] = 0;
    let mut cur = start;
    loop {
        let Some(&(p, _)) = edges.iter().filter(|&&(a, b)| b == cur && left[a]).min_by_key(|&&(a, _)| names[a]) else {
            return Err(path);
        };
        if seen[p] != usize::MAX {
            let mut cycle: Vec<usize> = path[seen[p]..].to_vec();
            cycle.reverse();
            // Start the report at the smallest name for a stable message.
            let k = (0..cycle.len()).min_by_key(|&k| names[cycle[k]]).unwrap_or(0);
            cycle.rotate_left(k);
            return Err(cycle);
        }
        seen[p] = path.len();
        path.push(p);
        cur = p;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ties_are_broken_by_name() {
        let names = ["c", "a", "b"];
        assert_eq!(execution_order(&names, &[]).unwrap(), vec![1, 2, 0]);
    }

    #[test]
    fn flow_before_name() {
        // z -> a: z must run first although it sorts last.
        let names = ["a", "z", "m"];
        assert_eq!(execution_order(&names, &[(1, 0)]).unwrap(), vec![2, 1, 0]);
    }

    #[test]
    fn cycle_is_reported_in_flow_order() {
        let names = ["a", "b", "c", "d"];
        let cyc = execution_order(&names, &[(0, 1), (1, 2), (2, 0), (3, 0)]).unwrap_err();
        assert_eq!(cyc, vec![0, 1, 2]);
    }
}
