//! Structure of a joint tree that the profile needs: the chain from the top node
//! down to the body's root (the joint whose translation moves the body).
//!
//! Many rigs have a static top node (`Reference`, `Armature`, a scene root) whose
//! child (`Hips`, `pelvis`) carries the real translation, and some carry root
//! motion on a top bone and the pelvis under it. Composing every translation and
//! rotation along the chain from the top down to the body's root gives the body's
//! world position whichever node moves.

/// One joint of a tree, as far as the root chain needs it.
#[derive(Clone, Debug)]
pub struct TreeJoint {
    pub parent: Option<usize>,
    pub has_translation: bool,
}

/// Fraction of a joint's descendants its largest child must hold for the chain to
/// go on down: a top node with one real child (and maybe a prop or an end bone)
/// continues, the pelvis (legs and spine) stops.
pub const DOMINANT: f64 = 0.8;

/// Indices from the top node down to the body's root.
///
/// From the top node, the chain steps to the child with the largest subtree while
/// that child holds at least [`DOMINANT`] of the joint's descendants (the joint is
/// not a branching point such as the pelvis) and either the joint has no
/// translation channels yet or the child has some (so a translating root above a
/// rotation-only chain, such as a tail, stops at the root).
pub fn root_chain(joints: &[TreeJoint]) -> Vec<usize> {
    let n = joints.len();
    if n == 0 {
        return Vec::new();
    }
    let mut children: Vec<Vec<usize>> = vec![Vec::new(); n];
    let mut top = None;
    for (i, j) in joints.iter().enumerate() {
        match j.parent {
            Some(p) if p < n && p != i => children[p].push(i),
            _ => {
                if top.is_none() {
                    top = Some(i);
                }
            }
        }
    }
    let Some(top) = top else { return Vec::new() };
    // subtree sizes: children come after parents in file order, but do not rely on it
    let mut size = vec![0usize; n];
    let mut order = Vec::with_capacity(n);
    let mut stack = vec![top];
    while let Some(j) = stack.pop() {
        order.push(j);
        stack.extend(children[j].iter().copied());
    }
    for &j in order.iter().rev() {
        size[j] = 1 + children[j].iter().map(|&c| size[c]).sum::<usize>();
    }
    let mut chain = vec![top];
    let mut j = top;
    let mut seen = vec![false; n];
    seen[top] = true;
    loop {
        let Some(&main) = children[j].iter().max_by_key(|&&c| (size[c], std::cmp::Reverse(c))) else { break };
        let below = (size[j] - 1) as f64;
        let dominant = size[main] as f64 >= DOMINANT * below;
        let translating = !joints[j].has_translation || joints[main].has_translation;
        if !dominant || !translating || seen[main] {
            break;
        }
        seen[main] = true;
        chain.push(main);
        j = main;
    }
    chain
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tree(parents: &[Option<usize>], trans: &[bool]) -> Vec<TreeJoint> {
        parents.iter().zip(trans).map(|(&parent, &t)| TreeJoint { parent, has_translation: t }).collect()
    }

    #[test]
    fn hips_root_is_its_own_chain() {
        // Hips -> LeftUpLeg, RightUpLeg, Spine -> Head
        let t = tree(&[None, Some(0), Some(0), Some(0), Some(3)], &[true, false, false, false, false]);
        assert_eq!(root_chain(&t), vec![0]);
    }

    #[test]
    fn static_top_node_steps_down_to_hips() {
        // Reference -> Hips -> (LeftUpLeg, RightUpLeg, Spine -> Head)
        let t = tree(&[None, Some(0), Some(1), Some(1), Some(1), Some(4)], &[true, true, false, false, false, false]);
        assert_eq!(root_chain(&t), vec![0, 1]);
        // an Armature without channels above the Hips
        let t = tree(&[None, Some(0), Some(1), Some(1), Some(1)], &[false, true, false, false, false]);
        assert_eq!(root_chain(&t), vec![0, 1]);
    }

    #[test]
    fn translating_root_over_rotation_only_chain_stops() {
        // a tail: root -> a -> b -> c, translation on the root only
        let t = tree(&[None, Some(0), Some(1), Some(2)], &[true, false, false, false]);
        assert_eq!(root_chain(&t), vec![0]);
    }

    #[test]
    fn a_small_prop_beside_the_body_does_not_stop_the_chain() {
        // Reference -> (Prop, Hips -> (L, R, Spine -> Chest -> Head))
        let mut parents = vec![None, Some(0), Some(0), Some(2), Some(2), Some(2), Some(5), Some(6)];
        let mut trans = vec![true, true, true, false, false, false, false, false];
        assert_eq!(root_chain(&tree(&parents, &trans)), vec![0, 2]);
        // but two equal subtrees are a branching point
        parents.push(Some(0));
        trans.push(false);
        for _ in 0..4 {
            let p = parents.len() - 1;
            parents.push(Some(p));
            trans.push(false);
        }
        assert_eq!(root_chain(&tree(&parents, &trans)), vec![0]);
    }
}
