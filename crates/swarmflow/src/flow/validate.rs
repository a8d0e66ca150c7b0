//! The checks a field's spec passes before anything is built: finite
//! parameters, positive radii, no sink inside a circle, no two circles
//! overlapping.

use super::{FieldSpec, Method, Obstacle};
use crate::error::FlowError;
use num_complex::Complex64;

pub(super) fn validate(spec: &FieldSpec) -> Result<(), FlowError> {
    for (k, o) in spec.obstacles.iter().enumerate() {
        if let Some(m) = &o.motion {
            m.check().map_err(|message| FlowError::InvalidParameter {
                what: format!("obstacle {k} motion"),
                message,
            })?;
        }
        if !(o.velocity.re.is_finite() && o.velocity.im.is_finite()) {
            return Err(FlowError::InvalidParameter {
                what: format!("obstacle {k}"),
                message: "velocity must be finite".into(),
            });
        }
    }
    validate_parameters(spec)
}

/// Every parameter in its range (the geometry apart).
fn validate_parameters(spec: &FieldSpec) -> Result<(), FlowError> {
    let finite = |z: Complex64| z.re.is_finite() && z.im.is_finite();
    if let Some(u) = spec.free.uniform
        && !(u.speed.is_finite() && u.speed >= 0.0 && u.angle.is_finite())
    {
        return Err(FlowError::InvalidParameter {
            what: "uniform flow".into(),
            message: format!("speed must be finite and >= 0, angle finite (got {} and {})", u.speed, u.angle),
        });
    }
    for (i, s) in spec.free.sinks.iter().enumerate() {
        if !(finite(s.at) && s.strength.is_finite() && s.capture >= 0.0 && s.capture.is_finite()) {
            return Err(FlowError::InvalidParameter {
                what: format!("sink {i}"),
                message: "position and strength must be finite and capture >= 0".into(),
            });
        }
    }
    for (k, o) in spec.obstacles.iter().enumerate() {
        if !finite(o.center) || !o.circulation.is_finite() {
            return Err(FlowError::InvalidParameter {
                what: format!("obstacle {k}"),
                message: "centre and circulation must be finite".into(),
            });
        }
        if !(o.radius > 0.0 && o.radius.is_finite()) {
            return Err(FlowError::InvalidParameter {
                what: format!("obstacle {k}"),
                message: format!("radius must be > 0 and finite, got {}", o.radius),
            });
        }
        if !(o.body > 0.0 && o.body <= o.radius) {
            return Err(FlowError::InvalidParameter {
                what: format!("obstacle {k}"),
                message: format!("body must be in (0, radius = {}], got {}", o.radius, o.body),
            });
        }
        sink_outside(spec, k, o)?;
        if let Some(r) = o.threshold
            && !(r > 0.0)
        {
            return Err(FlowError::InvalidParameter {
                what: format!("obstacle {k}"),
                message: format!("threshold radius must be > 0, got {r}"),
            });
        }
    }
    no_overlap(spec)?;
    if let Method::Thresholded { influence } = spec.method
        && !(influence > 0.0 && influence.is_finite())
    {
        return Err(FlowError::InvalidParameter {
            what: "thresholded method".into(),
            message: format!("influence must be > 0, got {influence}"),
        });
    }
    if let Some(e) = spec.escape
        && !(e.gain.is_finite() && e.omega.is_finite())
    {
        return Err(FlowError::InvalidParameter {
            what: "escape".into(),
            message: "gain and omega must be finite".into(),
        });
    }
    Ok(())
}

/// The geometry at one instant: no sink inside or on a circle, no two
/// circles overlapping or touching.
pub(super) fn check_geometry(spec: &FieldSpec) -> Result<(), FlowError> {
    for (k, o) in spec.obstacles.iter().enumerate() {
        sink_outside(spec, k, o)?;
    }
    no_overlap(spec)
}

fn sink_outside(spec: &FieldSpec, k: usize, o: &Obstacle) -> Result<(), FlowError> {
    for (i, s) in spec.free.sinks.iter().enumerate() {
        let d = (s.at - o.center).norm();
        if d <= o.radius {
            return Err(FlowError::SinkInsideObstacle {
                sink: i,
                obstacle: k,
                distance: d,
                radius: o.radius,
            });
        }
    }
    Ok(())
}

fn no_overlap(spec: &FieldSpec) -> Result<(), FlowError> {
    let disks: Vec<(Complex64, f64)> = spec.obstacles.iter().map(|o| (o.center, o.radius)).collect();
    if let Some((j, k)) = crate::geometry::first_overlap(&disks) {
        let (o, p) = (&spec.obstacles[k], &spec.obstacles[j]);
        return Err(FlowError::Overlap {
            first: j,
            second: k,
            distance: crate::geometry::abs(o.center - p.center),
            radii: o.radius + p.radius,
        });
    }
    Ok(())
}
