//! The scalar twin of the lane pass: each agent's velocity from what it
//! senses ([`crate::swarm::agent_velocity`], eq. 12 written plainly), over
//! every other agent, and the state's events by direct loops. O(N^2) per
//! pass: a reference that the lane pass is tested against, and a model of
//! what a new backend computes. It agrees with the lane pass to round-off
//! (sums in another order).

use super::{ChunkEvents, NO_PARTNER, Partners, PassInput, PassOutput, PassWork, VelocityPass};
use crate::flow::FlowField;
use crate::sim::sense::Observer;
use crate::swarm::{Connectivity, Sensing, agent_velocity};
use num_complex::Complex64;
use rayon::prelude::*;

/// Eq. 12 agent by agent, as one robot would compute it.
#[derive(Debug, Clone, Copy, Default)]
pub struct ScalarPass;

impl<F: FlowField + ?Sized> VelocityPass<F> for ScalarPass {
    fn run(&self, input: &PassInput<F>, work: &mut PassWork, out: PassOutput, events: Option<&mut Vec<ChunkEvents>>) -> bool {
        if (input.cancelled)() {
            return false;
        }
        // Every pair, at the positions given.
        work.searched = f64::INFINITY;
        let n = input.x.len();
        let gone = |i: usize| input.retired.is_some_and(|r| r[i]);
        let at = |i: usize| Complex64::new(input.x[i], input.y[i]);
        let random = input.world.swarm.is_some_and(|s| s.connectivity == Connectivity::Random);
        let two_r2 = 4.0 * input.agent_radius * input.agent_radius;
        let results: Vec<(Complex64, u32, ChunkEvents)> = (0..n)
            .into_par_iter()
            .map(|i| {
                let mut ev = ChunkEvents::new();
                if gone(i) {
                    return (Complex64::new(0.0, 0.0), NO_PARTNER, ev);
                }
                let z = at(i);
                let mut inside = false;
                for o in input.obstacles {
                    let (px, py) = (o.center.re - z.re, o.center.im - z.im);
                    let d2 = px * px + py * py;
                    ev.min_clearance = ev.min_clearance.min(d2.sqrt() - o.body);
                    inside |= d2 < o.body * o.body;
                }
                if inside {
                    ev.inside.push(i as u32);
                }
                for j in (0..n).filter(|&j| j != i && !gone(j)) {
                    let (dx, dy) = (input.x[j] - z.re, input.y[j] - z.im);
                    let d2 = dx * dx + dy * dy;
                    ev.min_pair = ev.min_pair.min(d2.sqrt());
                    if j > i && d2 < two_r2 {
                        ev.pairs.push((i as u32, j as u32));
                    }
                }
                let frozen = input.any_frozen && input.frozen[i];
                if frozen || input.events_only {
                    return (Complex64::new(0.0, 0.0), NO_PARTNER, ev);
                }
                // The others as this agent senses them.
                let (others, positions): (Vec<usize>, Vec<Complex64>) = sensed_others(input, i).into_iter().unzip();
                let flow = match input.frozen_flow {
                    None => input.world.flow.velocity(z, input.t),
                    Some(f) => f.velocity(z, input.t),
                };
                let sensing = Sensing {
                    position: z,
                    flow,
                    others: &positions,
                    obstacles: input.obstacles,
                    repellents: &input.world.repellents,
                };
                let laws = input.world.swarm.as_ref();
                let swarm_on = input.swarm_on;
                match input.partners {
                    Partners::Draw => {
                        let draw = random.then(|| input.rng.partner_draw(i, input.step));
                        let v = agent_velocity(laws, &sensing, swarm_on, draw);
                        let partner = v.partner.map_or(NO_PARTNER, |m| others[m] as u32);
                        (v.velocity, partner, ev)
                    }
                    Partners::Fixed(p) if random => {
                        let mut v = agent_velocity(None, &sensing, false, None).velocity;
                        if let Some(l) = laws.filter(|_| swarm_on)
                            && p[i] != NO_PARTNER
                            && let Some(m) = others.iter().position(|&j| j == p[i] as usize)
                        {
                            v += l.interaction.gazi_passino(z - positions[m]);
                        }
                        (v, p[i], ev)
                    }
                    Partners::Fixed(_) => (agent_velocity(laws, &sensing, swarm_on, None).velocity, NO_PARTNER, ev),
                }
            })
            .collect();
        let draw = matches!(input.partners, Partners::Draw) && random;
        let mut partner = out.partner;
        for (i, (v, p, _)) in results.iter().enumerate() {
            out.vx[i] = v.re;
            out.vy[i] = v.im;
            if draw && let Some(partner) = partner.as_deref_mut() {
                partner[i] = *p;
            }
        }
        if let Some(events) = events {
            events.extend(results.into_iter().map(|r| r.2));
        }
        true
    }
}

/// The others as agent `i` senses them at the input's step (MODEL.md
/// section 12): every agent but itself and the retired, where it is seen
/// (delayed), the missing ones left out, the rest with their noise; in
/// agent order.
pub fn sensed_others<F: FlowField + ?Sized>(input: &PassInput<F>, i: usize) -> Vec<(usize, Complex64)> {
    let (x, y) = input.seen.map_or((input.x, input.y), |s| (s.x, s.y));
    let observer: Option<Observer> = input.seen.filter(|s| s.draws()).map(|s| s.rng.observer(i, input.step));
    (0..x.len())
        .filter(|&j| j != i && !input.retired.is_some_and(|r| r[j]))
        .filter_map(|j| {
            let mut q = Complex64::new(x[j], y[j]);
            if let (Some(o), Some(seen)) = (observer, input.seen) {
                if seen.dropout > 0.0 && o.dropout(j as u32) < seen.dropout {
                    return None;
                }
                if seen.noise > 0.0 {
                    q += seen.noise * o.noise(j as u32);
                }
            }
            Some((j, q))
        })
        .collect()
}
