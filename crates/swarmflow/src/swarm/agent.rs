//! Paper eq. 12 for one agent, from what that agent senses itself:
//! `dx_i/dt = v_flow(x_i, t) + v_swarm_i + v_obs_i`.
//!
//! This is the scalar twin of the simulation's four-lane velocity pass
//! (`sim::pass`): the same laws (sensor range, view, line of sight, the
//! eq. 13 draw, Gazi-Passino, repellents), written plainly for code that
//! runs on one robot, or that checks the pass. It agrees with the pass to
//! round-off (the pass sums in another order, and its exponential is
//! within two ulp of the C library's); the tests hold it to `1e-12`.

use super::{Connectivity, Repellent, SwarmLaws, View, line_of_sight, neighbors, random_partner};
use crate::flow::Obstacle;
use num_complex::Complex64;

/// What one agent senses at one time.
#[derive(Debug, Clone, Copy)]
pub struct Sensing<'a> {
    /// Its position `x_i`.
    pub position: Complex64,
    /// The flow's velocity at it, `v_flow(x_i, t)`.
    pub flow: Complex64,
    /// The other agents it can detect, in agent order (the order decides
    /// the eq. 13 draw). Any superset of those in sensor range will do:
    /// range, view and line of sight are applied here.
    pub others: &'a [Complex64],
    /// The obstacles near it: any superset of those whose repellent
    /// reaches it and of those closer than `a_k + sensor_range` (which can
    /// hide a neighbour).
    pub obstacles: &'a [Obstacle],
    /// One repellent slot per obstacle of `obstacles`.
    pub repellents: &'a [Option<Repellent>],
}

/// One agent's velocity, term by term.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AgentVelocity {
    /// The whole of eq. 12: `flow + swarm + obstacles`.
    pub velocity: Complex64,
    /// `v_swarm_i`: the Gazi-Passino terms of the neighbours it follows.
    pub swarm: Complex64,
    /// `v_obs_i`: the repellents' push.
    pub obstacles: Complex64,
    /// Random connectivity: the index in [`Sensing::others`] of the partner
    /// drawn (`None`: no neighbour to draw, or another connectivity).
    pub partner: Option<usize>,
}

/// The neighbours that `laws` let agent `s.position` follow: in sensor
/// range, in view, and (but for `connectivity = "all"`) not hidden by an
/// obstacle; indices into `s.others`, in order.
pub fn visible_neighbors(laws: &SwarmLaws, s: &Sensing) -> Vec<usize> {
    let (x, y) = (s.position.re, s.position.im);
    let range2 = laws.sensor_range * laws.sensor_range;
    let heading = match laws.view {
        View::Front => neighbors::heading(s.flow),
        View::All => None,
    };
    s.others
        .iter()
        .enumerate()
        .filter(|&(_, &q)| {
            // The arithmetic of the pass: the same decisions.
            let (dx, dy) = (q.re - x, q.im - y);
            let d2 = dx * dx + dy * dy;
            let ahead = heading.is_none_or(|h| dx * h.re + dy * h.im > 0.0);
            d2 <= range2 && ahead
        })
        .filter(|&(_, &q)| laws.connectivity == Connectivity::All || !line_of_sight::blocked(s.obstacles, s.position, q))
        .map(|(j, _)| j)
        .collect()
}

/// Eq. 12 for one agent that is not frozen (a captured agent's velocity
/// is 0). `laws`: the swarm's laws (`None`: pure streamlines);
/// `swarm_on`: false while switching has turned the swarm term off; `draw`:
/// the uniform number in `[0, 1)` of the eq. 13 draw (random connectivity
/// only; the simulation's is `CounterRng::partner_draw(agent, step)`).
pub fn agent_velocity(laws: Option<&SwarmLaws>, s: &Sensing, swarm_on: bool, draw: Option<f64>) -> AgentVelocity {
    let mut push = Complex64::new(0.0, 0.0);
    for (o, r) in s.obstacles.iter().zip(s.repellents) {
        if let Some(r) = r {
            push += r.push(s.position, o.center, o.radius);
        }
    }
    let mut swarm = Complex64::new(0.0, 0.0);
    let mut partner = None;
    if let Some(laws) = laws.filter(|_| swarm_on) {
        let seen = visible_neighbors(laws, s);
        let g = &laws.interaction;
        if laws.connectivity == Connectivity::Random {
            let distances: Vec<f64> = seen
                .iter()
                .map(|&j| {
                    let (dx, dy) = (s.others[j].re - s.position.re, s.others[j].im - s.position.im);
                    (dx * dx + dy * dy).sqrt()
                })
                .collect();
            partner = draw.and_then(|u| random_partner::choose(&distances, u)).map(|m| seen[m]);
            if let Some(m) = partner {
                swarm = g.gazi_passino(s.position - s.others[m]);
            }
        } else {
            for &j in &seen {
                swarm += g.gazi_passino(s.position - s.others[j]);
            }
        }
    }
    AgentVelocity {
        velocity: s.flow + swarm + push,
        swarm,
        obstacles: push,
        partner,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::swarm::Interaction;

    fn c(x: f64, y: f64) -> Complex64 {
        Complex64::new(x, y)
    }

    fn laws(connectivity: Connectivity, view: View) -> SwarmLaws {
        SwarmLaws {
            interaction: Interaction::default(),
            sensor_range: 3.0,
            view,
            connectivity,
            switching: None,
        }
    }

    /// Two agents alone: `g(y) = -y (k1 - k2 exp(-|y|^2/k3))` exactly, the
    /// one behind following the one in front but not the other way round.
    #[test]
    fn two_agents_in_a_uniform_flow() {
        let others = [c(1.0, 0.0)];
        let s = Sensing {
            position: c(0.0, 0.0),
            flow: c(2.0, 0.0),
            others: &others,
            obstacles: &[],
            repellents: &[],
        };
        let l = laws(Connectivity::All, View::Front);
        let v = agent_velocity(Some(&l), &s, true, None);
        let w = 1.0 - 20.0 * (-1.0f64 / 0.2).exp();
        assert_eq!(v.swarm, c(w, 0.0));
        assert_eq!(v.velocity, c(2.0 + w, 0.0));
        // Seen from in front, the agent behind is out of view.
        let others = [c(0.0, 0.0)];
        let ahead = Sensing {
            position: c(1.0, 0.0),
            others: &others,
            ..s
        };
        assert_eq!(agent_velocity(Some(&l), &ahead, true, None).swarm, c(0.0, 0.0));
        // Out of range, or switched off: no swarm term.
        let far = [c(3.5, 0.0)];
        assert_eq!(
            agent_velocity(Some(&l), &Sensing { others: &far, ..s }, true, None).swarm,
            c(0.0, 0.0)
        );
        assert_eq!(agent_velocity(Some(&l), &s, false, None).velocity, c(2.0, 0.0));
    }

    /// An obstacle between two agents hides them from each other under line
    /// of sight, not under `all`; its repellent pushes outwards.
    #[test]
    fn line_of_sight_and_repellent() {
        let obstacles = [Obstacle::new(c(0.0, 0.0), 0.5)];
        let repellents = [Some(Repellent {
            strength: 2.0,
            width: 1.0,
            reach: 3.0,
        })];
        let others = [c(1.0, 0.0)];
        let s = Sensing {
            position: c(-1.0, 0.0),
            flow: c(0.0, 0.0),
            others: &others,
            obstacles: &obstacles,
            repellents: &repellents,
        };
        let hidden = agent_velocity(Some(&laws(Connectivity::LineOfSight, View::All)), &s, true, None);
        assert_eq!(hidden.swarm, c(0.0, 0.0));
        // (A / l) (x - b) exp(-|x - b|^2 / l), pointing away from the centre.
        assert_eq!(hidden.obstacles, c(-2.0 * (-1.0f64).exp(), 0.0));
        let seen = agent_velocity(Some(&laws(Connectivity::All, View::All)), &s, true, None);
        assert!(seen.swarm.re > 0.0);
    }

    /// Random connectivity follows the eq. 13 draw over the neighbours in
    /// agent order: d = 1 and 2 give p = 2/3 and 1/3.
    #[test]
    fn random_partner_follows_the_draw() {
        let others = [c(1.0, 0.0), c(0.0, 2.0)];
        let s = Sensing {
            position: c(0.0, 0.0),
            flow: c(0.0, 0.0),
            others: &others,
            obstacles: &[],
            repellents: &[],
        };
        let l = laws(Connectivity::Random, View::All);
        let g = l.interaction;
        let first = agent_velocity(Some(&l), &s, true, Some(0.6));
        assert_eq!(first.partner, Some(0));
        assert_eq!(first.swarm, g.gazi_passino(c(-1.0, 0.0)));
        let second = agent_velocity(Some(&l), &s, true, Some(0.7));
        assert_eq!(second.partner, Some(1));
        assert_eq!(agent_velocity(Some(&l), &s, true, None).partner, None);
    }
}
